// Output files as a set (temporaries, then renames undone on failure) and the
// SIGINT/SIGTERM handler that removes the temporaries before exiting.
#include "cezanne/common/output_files.h"

#include "cezanne/common/error.h"

#include <atomic>
#include <cerrno>
#include <csignal>
#include <cstring>
#include <system_error>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

namespace cz {

namespace fs = std::filesystem;

namespace {

// ---- The registry the signal handler reads ---------------------------------------
// Fixed storage, no allocation: the handler may only read it and call unlink.
constexpr int kSlots = 64;
constexpr size_t kPathBytes = 4096;
std::atomic<int> gSlotState[kSlots];  // 0 free, 1 being filled, 2 a temporary to remove
char gSlotPath[kSlots][kPathBytes];
std::atomic<int> gCommitting{0};      // renames under way: a signal waits for them
volatile std::sig_atomic_t gPendingSignal = 0;
bool gStderrTty = false;

int registerTemporary(const fs::path& p) {
    const std::string s = p.string();
    if (s.size() >= kPathBytes) return -1;  // no such path opens anyway
    for (int i = 0; i < kSlots; ++i) {
        int expected = 0;
        if (gSlotState[i].compare_exchange_strong(expected, 1)) {
            std::memcpy(gSlotPath[i], s.c_str(), s.size() + 1);
            gSlotState[i].store(2);
            return i;
        }
    }
    return -1;  // more than kSlots at once: not removed on a signal (never so many)
}

void unregisterTemporary(int slot) {
    if (slot >= 0) gSlotState[slot].store(0);
}

void writeAll(int fd, const char* s) {
    size_t n = std::strlen(s);
    while (n > 0) {
        const ssize_t w = ::write(fd, s, n);
        if (w <= 0) return;
        s += w, n -= size_t(w);
    }
}

// `written`: the signal came while a set was being renamed, and the set went through.
[[noreturn]] void cleanUpAndExit(int sig, bool written = false) {
    for (int i = 0; i < kSlots; ++i)
        if (gSlotState[i].load() == 2) ::unlink(gSlotPath[i]);
    if (gStderrTty) writeAll(2, "\n");  // off the progress bar's line
    writeAll(2, sig == SIGINT ? "cezanne: interrupted (SIGINT)" : "cezanne: terminated (SIGTERM)");
    writeAll(2, written ? "; the outputs were already complete\n"
                        : "; no output written, earlier files left as they were\n");
    ::_exit(128 + sig);
}

extern "C" void onSignal(int sig) {
    if (gCommitting.load()) {
        gPendingSignal = sig;  // commit() exits once the set is whole or undone
        return;
    }
    cleanUpAndExit(sig);
}

std::string errnoText(int e) { return std::error_code(e, std::generic_category()).message(); }

// Writes `bytes` to a new file at `path` (it must not exist). Returns 0 or an errno.
int writeFile(const fs::path& path, std::string_view bytes) {
    const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
    if (fd < 0) return errno;
    const char* p = bytes.data();
    size_t left = bytes.size();
    int err = 0;
    while (left > 0) {
        const ssize_t w = ::write(fd, p, left);
        if (w < 0) {
            if (errno == EINTR) continue;
            err = errno;
            break;
        }
        if (w == 0) {
            err = ENOSPC;
            break;
        }
        p += w, left -= size_t(w);
    }
    if (::close(fd) != 0 && err == 0) err = errno;
    return err;
}

bool isFolder(const fs::path& p) {
    struct stat st {};
    return ::stat(p.c_str(), &st) == 0 && S_ISDIR(st.st_mode);
}

bool pathExists(const fs::path& p) {
    struct stat st {};
    return ::lstat(p.c_str(), &st) == 0;
}

}  // namespace

fs::path temporaryFor(const fs::path& final, const char* tag) {
    static std::atomic<unsigned> counter{0};
    // Appended piece by piece: GCC 12 warns falsely (-Wrestrict) on "." + string.
    std::string name(1, '.');
    name += final.filename().string();
    name += '.';
    name += tag;
    name += '-';
    name += std::to_string(::getpid());
    name += '-';
    name += std::to_string(counter++);
    return final.parent_path() / name;
}

void makeFolderFor(const fs::path& file) {
    const fs::path dir = file.parent_path();
    if (dir.empty()) return;
    std::error_code ec;
    if (fs::is_directory(dir, ec)) return;
    fs::create_directories(dir, ec);
    if (ec || !fs::is_directory(dir))
        throw RenderError("cannot create folder '" + dir.string() + "' for '" + file.string() +
                          "': " + (ec ? ec.message() : std::string("not a folder")));
}

OutputSet::~OutputSet() { discard(); }

void OutputSet::discard() {
    for (size_t i = 0; i < temps_.size(); ++i) {
        ::unlink(temps_[i].c_str());
        unregisterTemporary(slots_[i]);
    }
    temps_.clear();
    slots_.clear();
    finals_.clear();
}

void OutputSet::stage(const fs::path& final, std::string_view bytes) {
    stageWith(final, [&](const fs::path& tmp) {
        if (const int err = writeFile(tmp, bytes))
            throw RenderError("cannot write '" + final.string() + "': " + errnoText(err));
    });
}

void OutputSet::stageWith(const fs::path& final, const std::function<void(const fs::path&)>& write) {
    for (const fs::path& f : finals_)
        if (f == final) throw RenderError("'" + final.string() + "' is written twice");
    makeFolderFor(final);
    const fs::path tmp = temporaryFor(final);
    // Registered before the file exists, so a signal in between cannot miss it.
    const int slot = registerTemporary(tmp);
    finals_.push_back(final);
    temps_.push_back(tmp);
    slots_.push_back(slot);
    write(tmp);  // on a throw the destructor removes what it left
}

void OutputSet::commit() {
    // A folder where a file goes would fail its rename: find it before anything moves.
    for (const fs::path& f : finals_)
        if (isFolder(f))
            throw RenderError("cannot write '" + f.string() + "': a folder of that name is in the way");

    gCommitting.store(1);
    struct Backup {
        fs::path path;
        bool existed = false;  // the final name held a file before
        bool had = false;      // ... kept under `path`
    };
    std::vector<Backup> backups(finals_.size());
    std::string failure;
    size_t renamed = 0;
    // The earlier files stay reachable under a hard link until the new set is whole.
    for (size_t i = 0; i < finals_.size(); ++i) {
        if (!pathExists(finals_[i])) continue;
        backups[i].existed = true;
        backups[i].path = temporaryFor(finals_[i], "old");
        // Where the file system has no hard links the earlier file cannot be kept
        // aside: the set is still renamed, only a rename failing midway (after the
        // folder check above) could then not be undone for this name.
        backups[i].had = ::link(finals_[i].c_str(), backups[i].path.c_str()) == 0;
    }
    while (renamed < finals_.size()) {
        if (::rename(temps_[renamed].c_str(), finals_[renamed].c_str()) != 0) {
            failure = "cannot write '" + finals_[renamed].string() + "': " + errnoText(errno);
            break;
        }
        ++renamed;
    }

    if (!failure.empty()) {
        // Undo: the names renamed so far get their earlier file back, or go.
        for (size_t k = 0; k < renamed; ++k) {
            if (backups[k].had)
                ::rename(backups[k].path.c_str(), finals_[k].c_str());
            else if (!backups[k].existed)
                ::unlink(finals_[k].c_str());
            // (existed without a backup: the new file stays rather than none at all)
        }
    }
    for (const Backup& b : backups)
        if (b.had) ::unlink(b.path.c_str());  // gone already where it was restored
    if (failure.empty()) {
        for (int slot : slots_) unregisterTemporary(slot);
        temps_.clear();
        slots_.clear();
    }
    gCommitting.store(0);
    if (gPendingSignal) {
        const bool written = failure.empty();
        discard();
        cleanUpAndExit(gPendingSignal, written);
    }
    if (!failure.empty()) throw RenderError(failure);
}

void installSignalCleanup() {
    gStderrTty = ::isatty(2) != 0;
    struct sigaction sa {};
    sa.sa_handler = onSignal;
    sigemptyset(&sa.sa_mask);
    sa.sa_flags = 0;
    sigaction(SIGINT, &sa, nullptr);
    sigaction(SIGTERM, &sa, nullptr);
    std::signal(SIGXFSZ, SIG_IGN);
}

void writeFileAtomic(const std::filesystem::path& path, std::string_view bytes) {
    OutputSet set;
    set.stage(path, bytes);
    set.commit();
}

}  // namespace cz
