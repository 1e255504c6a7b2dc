// Outputs as a set: whole or not at all, the earlier files kept on any failure,
// -o endings refused, SIGINT/SIGTERM and a full disk (ulimit -f) leaving nothing
// half-written.
#include "cezanne/common/error.h"
#include "cezanne/common/output_files.h"
#include "cezanne/image/exr.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <csignal>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <thread>
#include <vector>

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

extern char** environ;

namespace fs = std::filesystem;

namespace {

class OutputFiles : public ::testing::Test {
protected:
    fs::path dir;
    void SetUp() override {
        const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
        dir = fs::temp_directory_path() /
              ("cz_out_" + std::to_string(::getpid()) + "_" + info->name());
        fs::remove_all(dir);
        fs::create_directories(dir);
    }
    void TearDown() override { fs::remove_all(dir); }

    std::vector<std::string> listing(const fs::path& d) const {
        std::vector<std::string> names;
        for (const auto& e : fs::directory_iterator(d)) names.push_back(e.path().filename());
        std::sort(names.begin(), names.end());
        return names;
    }
    std::vector<std::string> listing() const { return listing(dir); }
};

std::string readBytes(const fs::path& p) {
    std::ifstream f(p, std::ios::binary);
    return {std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>()};
}

void writeBytes(const fs::path& p, const std::string& s) {
    std::ofstream f(p, std::ios::binary);
    f << s;
}

cz::Image smallImage() {
    cz::Image img(8, 6);
    for (auto& p : img.pixels) p.r = 0.5f;
    return img;
}

// Runs a shell command; its exit code (-1 if killed).
int shell(const std::string& cmd) {
    const int status = std::system(cmd.c_str());
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

const std::string kBinary = CZ_BINARY;
const std::string kScene = std::string(CZ_SOURCE_DIR) + "/scenes/default.toml";

// Whether process `pid` has a handler for `sig`: its SigCgt mask in /proc.
bool catches(pid_t pid, int sig) {
    std::ifstream in("/proc/" + std::to_string(pid) + "/status");
    for (std::string line; std::getline(in, line);)
        if (line.rfind("SigCgt:", 0) == 0) return (std::stoull(line.substr(7), nullptr, 16) >> (sig - 1)) & 1u;
    return false;
}

}  // namespace

TEST_F(OutputFiles, SetIsWrittenWholeWithNoTemporaries) {
    {
        cz::OutputSet set;
        set.stage(dir / "a.txt", "alpha");
        set.stage(dir / "sub" / "b.txt", "beta");
        EXPECT_EQ(listing(dir / "sub").size(), 1u);  // a temporary, not b.txt yet
        EXPECT_FALSE(fs::exists(dir / "sub" / "b.txt"));
        set.commit();
    }
    EXPECT_EQ(readBytes(dir / "a.txt"), "alpha");
    EXPECT_EQ(readBytes(dir / "sub" / "b.txt"), "beta");
    EXPECT_EQ(listing(), (std::vector<std::string>{"a.txt", "sub"}));
    EXPECT_EQ(listing(dir / "sub"), std::vector<std::string>{"b.txt"});
}

TEST_F(OutputFiles, UncommittedSetLeavesNothing) {
    writeBytes(dir / "a.txt", "earlier");
    {
        cz::OutputSet set;
        set.stage(dir / "a.txt", "new");
        set.stage(dir / "b.txt", "new");
    }  // dropped: a failure between staging and commit
    EXPECT_EQ(listing(), std::vector<std::string>{"a.txt"});
    EXPECT_EQ(readBytes(dir / "a.txt"), "earlier");
}

// The bug this replaces: the PNG's name was a folder, the EXR was renamed first
// and then deleted, and the earlier render's EXR was lost.
TEST_F(OutputFiles, FolderWhereThePngGoesKeepsTheEarlierExr) {
    cz::RenderMetadata meta;
    cz::writeRender(dir / "r.exr", smallImage(), meta);
    const std::string earlier = readBytes(dir / "r.exr");
    fs::remove(dir / "r.png");
    fs::create_directories(dir / "r.png" / "keep");
    cz::Image other = smallImage();
    other.pixels[0].r = 0.25f;
    EXPECT_THROW(cz::writeRender(dir / "r.exr", other, meta), cz::RenderError);
    EXPECT_EQ(readBytes(dir / "r.exr"), earlier);
    EXPECT_EQ(listing(), (std::vector<std::string>{"r.exr", "r.png"}));
    EXPECT_EQ(listing(dir / "r.png"), std::vector<std::string>{"keep"});
}

// A rename that fails after another went through: the first name gets its earlier
// file back, the second was never touched.
TEST_F(OutputFiles, FailedRenameRestoresTheFilesRenamedBefore) {
    fs::create_directories(dir / "one");
    fs::create_directories(dir / "two");
    writeBytes(dir / "one" / "a.txt", "earlier a");
    cz::OutputSet set;
    set.stage(dir / "one" / "a.txt", "new a");
    set.stage(dir / "two" / "b.txt", "new b");
    fs::remove_all(dir / "two");  // the second folder goes; a file takes its name
    writeBytes(dir / "two", "not a folder");
    EXPECT_THROW(set.commit(), cz::RenderError);
    EXPECT_EQ(readBytes(dir / "one" / "a.txt"), "earlier a");
    EXPECT_EQ(listing(dir / "one"), std::vector<std::string>{"a.txt"});
    EXPECT_EQ(readBytes(dir / "two"), "not a folder");

    // And where there was no earlier file, the new one goes again.
    fs::remove(dir / "two");
    fs::create_directories(dir / "two");
    cz::OutputSet fresh;
    fresh.stage(dir / "one" / "c.txt", "new c");
    fresh.stage(dir / "two" / "d.txt", "new d");
    fs::remove_all(dir / "two");
    writeBytes(dir / "two", "not a folder");
    EXPECT_THROW(fresh.commit(), cz::RenderError);
    EXPECT_EQ(listing(dir / "one"), std::vector<std::string>{"a.txt"});
}

TEST_F(OutputFiles, WritingIntoAFileFailsCleanly) {
    writeBytes(dir / "plain", "a regular file\n");
    cz::OutputSet set;
    set.stage(dir / "ok.txt", "fine");
    EXPECT_THROW(set.stage(dir / "plain" / "x.txt", "no"), cz::RenderError);
    EXPECT_THROW(set.stage(dir / "ok.txt", "twice"), cz::RenderError);
}

TEST_F(OutputFiles, RequiresTheExtension) {
    EXPECT_NO_THROW(cz::requireExtension("a/out.exr", ".exr", "-o"));
    EXPECT_NO_THROW(cz::requireExtension("OUT.EXR", ".exr", "-o"));
    for (const char* bad : {"out.xyz", "out", "out.exr.png", ".exr", "out.png"}) {
        try {
            cz::requireExtension(bad, ".exr", "-o");
            ADD_FAILURE() << bad;
        } catch (const cz::InputError& e) {
            EXPECT_NE(std::string(e.what()).find("expected a .exr file"), std::string::npos);
            EXPECT_NE(std::string(e.what()).find(bad), std::string::npos);
        }
    }
    EXPECT_THROW(cz::writeRender(dir / "out.xyz", smallImage(), {}), cz::InputError);
    EXPECT_TRUE(listing().empty());
}

// A signal while outputs are staged: the handler removes the temporaries and exits
// 143 (SIGTERM) or 130 (SIGINT); the earlier file stays.
TEST_F(OutputFiles, SignalWhileWritingRemovesTheTemporaries) {
    GTEST_FLAG_SET(death_test_style, "threadsafe");
    writeBytes(dir / "a.exr", "earlier");
    for (const int sig : {SIGTERM, SIGINT}) {
        EXPECT_EXIT(
            {
                cz::installSignalCleanup();
                cz::OutputSet set;
                set.stage(dir / "a.exr", "new bytes");
                set.stage(dir / "a.png", "new bytes");
                std::raise(sig);
                std::_Exit(0);  // not reached
            },
            ::testing::ExitedWithCode(128 + sig),
            sig == SIGINT ? "interrupted \\(SIGINT\\); no output written" : "terminated \\(SIGTERM\\)");
        EXPECT_EQ(listing(), std::vector<std::string>{"a.exr"});
        EXPECT_EQ(readBytes(dir / "a.exr"), "earlier");
    }
}

TEST_F(OutputFiles, CommandsRefuseOtherEndings) {
    const std::string q = " --quiet --width 16 --height 12 2>" + (dir / "err.txt").string();
    EXPECT_EQ(shell(kBinary + " render " + kScene + " -o " + (dir / "out.xyz").string() + q), 2);
    EXPECT_NE(readBytes(dir / "err.txt").find("expected a .exr file"), std::string::npos);
    EXPECT_EQ(shell(kBinary + " raster " + kScene + " -o " + (dir / "out.png").string() + q), 2);
    EXPECT_EQ(listing(), std::vector<std::string>{"err.txt"});

    ASSERT_EQ(shell(kBinary + " render " + kScene + " -o " + (dir / "in.exr").string() + q), 0);
    const std::string err = " --quiet 2>" + (dir / "err.txt").string();
    EXPECT_EQ(shell(kBinary + " paint " + (dir / "in.exr").string() + " -o " +
                    (dir / "p.xyz").string() + err),
              2);
    EXPECT_NE(readBytes(dir / "err.txt").find("expected a .png file"), std::string::npos);
    EXPECT_EQ(shell(kBinary + " paint " + (dir / "in.exr").string() + " -o " +
                    (dir / "p.exr").string() + err),
              2);
    EXPECT_EQ(listing(), (std::vector<std::string>{"err.txt", "in.exr", "in.png"}));
}

// A file size limit (a disk that fills up): exit 1 with a message naming the file,
// the earlier pair untouched, no temporary left.
TEST_F(OutputFiles, FullDiskKeepsTheEarlierOutput) {
    const fs::path out = dir / "out.exr";
    const std::string render = kBinary + " render " + kScene + " -o " + out.string() + " --quiet";
    ASSERT_EQ(shell(render + " --width 160 --height 120"), 0);
    const std::string exr = readBytes(out), png = readBytes(dir / "out.png");
    ASSERT_GT(exr.size(), 64u * 1024u);
    // 32 KiB (bash counts -f in 1024-byte blocks): the EXR does not fit.
    const fs::path err = dir.parent_path() / (dir.filename().string() + ".err");
    const int rc = shell("bash -c 'ulimit -f 32; exec " + render + " --width 200 --height 150' 2>" + err.string());
    const std::string msg = readBytes(err);
    fs::remove(err);
    EXPECT_EQ(rc, 1) << msg;
    EXPECT_NE(msg.find("cannot write '" + out.string() + "'"), std::string::npos) << msg;
    EXPECT_EQ(std::count(msg.begin(), msg.end(), '\n'), 1) << msg;
    EXPECT_EQ(readBytes(out), exr);
    EXPECT_EQ(readBytes(dir / "out.png"), png);
    EXPECT_EQ(listing(), (std::vector<std::string>{"out.exr", "out.png"}));
}

// SIGINT and SIGTERM in the middle of a long render: exit 130 / 143, one line on
// stderr, no file written or left behind, the earlier output as it was.
TEST_F(OutputFiles, SignalDuringARenderLeavesNoFile) {
    writeBytes(dir / "out.exr", "earlier");
    const std::string out = (dir / "out.exr").string();
    for (const int sig : {SIGINT, SIGTERM}) {
        const fs::path err = dir.parent_path() / (dir.filename().string() + ".err");
        std::vector<std::string> args = {kBinary, "render", kScene, "--width", "1200", "--height",
                                         "900", "--spp", "16", "--threads", "1", "-o", out};
        std::vector<char*> argv;
        for (auto& a : args) argv.push_back(a.data());
        argv.push_back(nullptr);
        posix_spawn_file_actions_t fa;
        posix_spawn_file_actions_init(&fa);
        posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);
        posix_spawn_file_actions_addopen(&fa, 2, err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
        pid_t pid = 0;
        ASSERT_EQ(posix_spawn(&pid, kBinary.c_str(), &fa, nullptr, argv.data(), environ), 0);
        posix_spawn_file_actions_destroy(&fa);
        // Well into the render (start-up and scene build take a few tens of ms; the
        // render several seconds).
        std::this_thread::sleep_for(std::chrono::milliseconds(700));
        // A slow start (the suite under the sanitizers at nice 19 on a loaded machine)
        // may not have installed the handlers yet: wait until the kernel lists the
        // signal as caught (SigCgt in /proc/PID/status), for at most 60 s.
        for (int i = 0; i < 600 && !catches(pid, sig); ++i)
            std::this_thread::sleep_for(std::chrono::milliseconds(100));
        ::kill(pid, sig);
        int status = 0;
        ASSERT_EQ(::waitpid(pid, &status, 0), pid);
        const std::string msg = readBytes(err);
        fs::remove(err);
        ASSERT_TRUE(WIFEXITED(status)) << msg;
        EXPECT_EQ(WEXITSTATUS(status), 128 + sig) << msg;
        EXPECT_NE(msg.find(sig == SIGINT ? "cezanne: interrupted (SIGINT)" : "cezanne: terminated (SIGTERM)"),
                  std::string::npos)
            << msg;
        EXPECT_EQ(std::count(msg.begin(), msg.end(), '\n'), 1) << msg;
        EXPECT_EQ(listing(), std::vector<std::string>{"out.exr"});
        EXPECT_EQ(readBytes(dir / "out.exr"), "earlier");
    }
}
