// The bad-input corpus (tests/bad_input/cases.txt): each case runs the cezanne
// binary on a bad scene, mesh, EXR or command line and must exit with the code the
// case states, print one "cezanne: error:" line matching its pattern, and leave the
// output folder exactly as it was (outputs made beforehand untouched, nothing new).
#include <gtest/gtest.h>

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <regex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

namespace fs = std::filesystem;

namespace {

struct Case {
    int line = 0;
    std::string name;
    int exitCode = 0;
    std::string pattern;
    std::string args;
};

std::string trim(const std::string& s) {
    const size_t a = s.find_first_not_of(" \t"), b = s.find_last_not_of(" \t");
    return a == std::string::npos ? "" : s.substr(a, b - a + 1);
}

std::vector<Case> readCases(const fs::path& file) {
    std::vector<Case> cases;
    std::ifstream in(file);
    std::string line;
    int n = 0;
    while (std::getline(in, line)) {
        ++n;
        if (trim(line).empty() || trim(line)[0] == '#') continue;
        // name | exit | pattern | arguments, split on " | " (a pattern may hold "a|b")
        std::vector<std::string> f;
        size_t from = 0;
        for (int k = 0; k < 3; ++k) {
            const size_t bar = line.find(" | ", from);
            if (bar == std::string::npos) break;
            f.push_back(trim(line.substr(from, bar - from)));
            from = bar + 3;
        }
        f.push_back(trim(line.substr(std::min(from, line.size()))));
        if (f.size() != 4) {
            ADD_FAILURE() << file << ":" << n << ": expected 'name | exit | pattern | args'";
            continue;
        }
        cases.push_back({n, f[0], std::stoi(f[1]), f[2], f[3]});
    }
    return cases;
}

std::string replaceAll(std::string s, const std::string& from, const std::string& to) {
    for (size_t p = s.find(from); p != std::string::npos; p = s.find(from, p + to.size()))
        s.replace(p, from.size(), to);
    return s;
}

std::string readFile(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    std::ostringstream s;
    s << in.rdbuf();
    return s.str();
}

// Every path under `dir` with its bytes ("<dir>" for folders).
std::map<std::string, std::string> snapshot(const fs::path& dir) {
    std::map<std::string, std::string> out;
    for (const auto& e : fs::recursive_directory_iterator(dir)) {
        const std::string rel = fs::relative(e.path(), dir).string();
        out[rel] = e.is_directory() ? "<dir>" : readFile(e.path());
    }
    return out;
}

// Runs `cezanne ARGS` in `cwd`, stderr into `err`; returns the exit code (128 + signal
// when killed).
int runCezanne(const std::vector<std::string>& args, const fs::path& cwd, std::string& err) {
    const fs::path errFile = cwd.parent_path() / (cwd.filename().string() + ".stderr");
    // Everything the child needs is made before fork: between fork and exec it may only
    // make async-signal-safe calls (other threads run cases too).
    std::vector<std::string> copy = args;
    // CZ_BAD_INPUT_BINARY runs the corpus against another build (scripts/input_classes.py).
    const char* other = std::getenv("CZ_BAD_INPUT_BINARY");
    std::string bin = other && *other ? other : CZ_BINARY;
    std::vector<char*> argv{bin.data()};
    for (std::string& a : copy) argv.push_back(a.data());
    argv.push_back(nullptr);
    const std::string errPath = errFile.string(), dir = cwd.string();
    const pid_t pid = fork();
    if (pid == 0) {
        const int e = open(errPath.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
        const int o = open("/dev/null", O_WRONLY);
        if (e < 0 || o < 0 || chdir(dir.c_str()) != 0) _exit(126);
        dup2(e, 2);
        dup2(o, 1);
        execv(bin.c_str(), argv.data());
        _exit(127);
    }
    // A case that hangs is killed after two minutes (it fails with 128 + SIGKILL).
    int status = 0;
    for (int waited = 0; waitpid(pid, &status, WNOHANG) == 0; ++waited) {
        if (waited == 120 * 20) {
            kill(pid, SIGKILL);
            waitpid(pid, &status, 0);
            break;
        }
        usleep(50000);
    }
    err = readFile(errFile);
    fs::remove(errFile);
    if (WIFSIGNALED(status)) return 128 + WTERMSIG(status);
    return WEXITSTATUS(status);
}

// The outputs a run might write or replace, made before it runs.
void preCreateOutputs(const fs::path& dir) {
    for (const char* name : {"out.exr", "out.png", "out.paint.exr", "out.paint.png", "p.png",
                             "p.exr", "diff.png", "s.svg"}) {
        std::ofstream(dir / name) << "an earlier output: " << name << "\n";
    }
}

// Returns "" when the case holds, else what went wrong.
std::string runCase(const Case& c, const fs::path& tmpRoot) {
    const fs::path in = fs::path(CZ_SOURCE_DIR) / "tests" / "bad_input";
    const fs::path out = tmpRoot / c.name;
    fs::create_directories(out);
    preCreateOutputs(out);
    const auto before = snapshot(out);

    std::string args = replaceAll(c.args, "{in}", in.string());
    args = replaceAll(args, "{root}", CZ_SOURCE_DIR);
    args = replaceAll(args, "{out}", out.string());
    std::vector<std::string> argv;
    std::stringstream ss(args);
    for (std::string a; ss >> a;) argv.push_back(a == "{empty}" ? "" : a);

    std::string err;
    const int rc = runCezanne(argv, out, err);
    std::ostringstream problems;
    if (rc != c.exitCode) problems << "exit " << rc << ", expected " << c.exitCode << "; ";
    // One error line; anything else on stderr must be a warning.
    std::vector<std::string> errors;
    std::stringstream lines(err);
    for (std::string l; std::getline(lines, l);) {
        if (l.rfind("cezanne: error: ", 0) == 0) errors.push_back(l);
        else if (l.rfind("cezanne: warning: ", 0) != 0) problems << "stray stderr line '" << l << "'; ";
    }
    if (errors.size() != 1) {
        problems << errors.size() << " error lines, expected 1; ";
    } else if (!std::regex_search(errors[0], std::regex(c.pattern))) {
        problems << "message does not match /" << c.pattern << "/; ";
    }
    if (snapshot(out) != before) problems << "the output folder changed; ";
    const std::string p = problems.str();
    return p.empty() ? "" : p + "stderr: " + err;
}

}  // namespace

TEST(BadInput, EveryCaseExitsWithItsCodeAndMessageAndTouchesNoOutput) {
    const fs::path table = fs::path(CZ_SOURCE_DIR) / "tests" / "bad_input" / "cases.txt";
    const std::vector<Case> cases = readCases(table);
    ASSERT_GE(cases.size(), 80u) << "the corpus shrank";
    const fs::path tmp = fs::temp_directory_path() / ("cezanne-bad-input-" + std::to_string(getpid()));
    fs::remove_all(tmp);
    fs::create_directories(tmp);

    // Cases run a few at a time: each is a process start (about 0.4 s) and little else.
    std::vector<std::string> results(cases.size());
    std::atomic<size_t> next{0};
    std::vector<std::thread> pool;
    for (int t = 0; t < 3; ++t)
        pool.emplace_back([&] {
            for (size_t i; (i = next++) < cases.size();) results[i] = runCase(cases[i], tmp);
        });
    for (auto& th : pool) th.join();

    for (size_t i = 0; i < cases.size(); ++i)
        EXPECT_EQ(results[i], "") << "cases.txt:" << cases[i].line << " " << cases[i].name;
    fs::remove_all(tmp);
}
