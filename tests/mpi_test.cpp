// `cezanne render --mpi` under mpirun: the same bytes as one process at 1 and 2
// threads on 2 and 4 ranks, and a rank killed mid-render fails the whole job,
// naming the rank and leaving no output. Skipped where mpirun or MPI is missing.
#include "cezanne/distrib/mpi.h"

#include <gtest/gtest.h>

#include <sys/wait.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include <unistd.h>

namespace fs = std::filesystem;

namespace {

bool haveMpirun() { return std::system("command -v mpirun > /dev/null 2>&1") == 0; }

#define SKIP_WITHOUT_MPI()                                                              \
    do {                                                                                \
        if (!cz::mpiAvailable()) GTEST_SKIP() << "this build has no MPI";                \
        if (!haveMpirun()) GTEST_SKIP() << "mpirun is not installed";                   \
    } while (0)

// Shared memory between the ranks, no network (CI has none beyond loopback), and
// root allowed (CI runs as root).
std::string mpirun(int ranks, const std::string& extra = "") {
    return "mpirun --allow-run-as-root --oversubscribe --mca btl self,vader "
           "--mca btl_vader_single_copy_mechanism none " + extra + " -np " + std::to_string(ranks) + " ";
}

std::string readAll(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

struct Outcome {
    int status = -1;  // as std::system gives it
    std::string out;  // stdout and stderr
    int exitCode() const { return WIFEXITED(status) ? WEXITSTATUS(status) : -1; }
};

Outcome run(const std::string& cmd, const fs::path& log) {
    Outcome r;
    r.status = std::system((cmd + " > " + log.string() + " 2>&1").c_str());
    r.out = readAll(log);
    return r;
}

// One folder a test and a process: two suites run at once (two checkouts, or the
// sanitizer build beside the release one) must not share it.
fs::path freshDir(const std::string& name) {
    const fs::path dir = fs::temp_directory_path() / ("cz_mpi_test_" + name + "_" + std::to_string(::getpid()));
    fs::remove_all(dir);
    fs::create_directories(dir);
    return dir;
}

std::string scenePath(const std::string& scene) {
    return std::string(CZ_SOURCE_DIR) + "/scenes/" + scene + ".toml";
}

// 80x60 at 2 spp: 20 tiles of 16 px, one per job, so every rank gets some.
const std::string kSize = " --width 80 --height 60 --spp 2";

std::string render(const std::string& scene, const fs::path& out, int threads) {
    return std::string(CZ_BINARY) + " render " + scenePath(scene) + " -o " + out.string() + kSize +
           " --threads " + std::to_string(threads);
}

// The tiles each rank rendered, from the `mpi:` summary line.
std::vector<long> tilesPerRank(const std::string& out) {
    std::smatch m;
    std::vector<long> tiles;
    if (!std::regex_search(out, m, std::regex("tiles per rank ([0-9 ]+);"))) return tiles;
    std::istringstream in(m[1].str());
    for (long n; in >> n;) tiles.push_back(n);
    return tiles;
}

void expectSameBytes(const std::string& scene) {
    const fs::path dir = freshDir(scene);
    const fs::path ref = dir / "one.exr";
    Outcome r = run(render(scene, ref, 1), dir / "one.log");
    ASSERT_EQ(r.exitCode(), 0) << r.out;
    const std::string exr = readAll(ref), png = readAll(dir / "one.png");
    ASSERT_GT(exr.size(), 1000u);
    ASSERT_GT(png.size(), 100u);

    const fs::path two = dir / "two.exr";
    r = run(render(scene, two, 2), dir / "two.log");
    ASSERT_EQ(r.exitCode(), 0) << r.out;
    EXPECT_TRUE(readAll(two) == exr) << scene << ": 2 threads";

    for (int ranks : {2, 4})
        for (int threads : {1, 2}) {
            if (ranks == 4 && threads == 2) continue;  // 8 threads on a CI box: 4 x 1 is the oversubscribed case
            const std::string name = "mpi" + std::to_string(ranks) + "x" + std::to_string(threads);
            const fs::path out = dir / (name + ".exr");
            r = run(mpirun(ranks) + render(scene, out, threads) + " --mpi", dir / (name + ".log"));
            ASSERT_EQ(r.exitCode(), 0) << r.out;
            EXPECT_TRUE(readAll(out) == exr) << scene << ": " << name << " EXR differs";
            EXPECT_TRUE(readAll(dir / (name + ".png")) == png) << scene << ": " << name << " PNG differs";
            // Every rank rendered a share (rank 0 queues two jobs at each rank
            // before taking its own), and every tile came once.
            const std::vector<long> tiles = tilesPerRank(r.out);
            ASSERT_EQ(tiles.size(), size_t(ranks)) << r.out;
            long sum = 0;
            for (long n : tiles) {
                EXPECT_GT(n, 0) << r.out;
                sum += n;
            }
            EXPECT_EQ(sum, 20) << r.out;
        }
    fs::remove_all(dir);
}

}  // namespace

TEST(Mpi, PerspectiveSameBytesAsOneProcess) {
    SKIP_WITHOUT_MPI();
    expectSameBytes("perspective");
}

TEST(Mpi, DefaultSceneSameBytesAsOneProcess) {
    SKIP_WITHOUT_MPI();
    expectSameBytes("default");
}

// Two subsets, the cylindrical one placed by fitting on rank 0 and broadcast.
TEST(Mpi, FittedWorkshopSameBytesAsOneProcess) {
    SKIP_WITHOUT_MPI();
    expectSameBytes("workshop");
}

// --paint after an MPI render paints on rank 0, from the gathered render: the
// painting has the bytes of the one-process one.
TEST(Mpi, PaintAfterMpiRenderSameBytes) {
    SKIP_WITHOUT_MPI();
    const fs::path dir = freshDir("paint");
    Outcome r = run(render("default", dir / "one.exr", 1) + " --paint", dir / "one.log");
    ASSERT_EQ(r.exitCode(), 0) << r.out;
    r = run(mpirun(2) + render("default", dir / "mpi.exr", 1) + " --paint --mpi", dir / "mpi.log");
    ASSERT_EQ(r.exitCode(), 0) << r.out;
    for (const char* ext : {".exr", ".png", ".paint.exr", ".paint.png"}) {
        const std::string one = readAll(dir / ("one" + std::string(ext)));
        EXPECT_GT(one.size(), 100u) << ext;
        EXPECT_TRUE(readAll(dir / ("mpi" + std::string(ext))) == one) << ext << " differs";
    }
    fs::remove_all(dir);
}

// More ranks than jobs: a 24x8 image has 2 tiles, so two of the four ranks get
// none and are told at once that there is nothing to do.
TEST(Mpi, MoreRanksThanTiles) {
    SKIP_WITHOUT_MPI();
    const fs::path dir = freshDir("few");
    const std::string size = " --width 24 --height 8 --spp 2 --threads 1";
    const std::string scene = std::string(CZ_BINARY) + " render " + scenePath("perspective") + size;
    Outcome r = run(scene + " -o " + (dir / "one.exr").string(), dir / "one.log");
    ASSERT_EQ(r.exitCode(), 0) << r.out;
    r = run(mpirun(4) + scene + " --mpi -o " + (dir / "mpi.exr").string(), dir / "mpi.log");
    ASSERT_EQ(r.exitCode(), 0) << r.out;
    EXPECT_TRUE(readAll(dir / "mpi.exr") == readAll(dir / "one.exr"));
    const std::vector<long> tiles = tilesPerRank(r.out);
    ASSERT_EQ(tiles.size(), 4u) << r.out;
    EXPECT_EQ(tiles[0] + tiles[1] + tiles[2] + tiles[3], 2) << r.out;
    fs::remove_all(dir);
}

// sweep --mpi: whole cells over the ranks; rank 0's sheet and kept EXRs are the
// bytes one process writes.
TEST(Mpi, SweepSameBytesAsOneProcess) {
    SKIP_WITHOUT_MPI();
    const fs::path dir = freshDir("sweep");
    const std::string sweep = std::string(CZ_BINARY) + " sweep " + scenePath("default") +
                              " --param camera.fov=40,60 --param projection.blend.n[0]=-1,1" + kSize +
                              " --threads 1 --keep";
    Outcome r = run(sweep + " -o " + (dir / "one.png").string(), dir / "one.log");
    ASSERT_EQ(r.exitCode(), 0) << r.out;
    r = run(mpirun(2) + sweep + " --mpi -o " + (dir / "mpi.png").string(), dir / "mpi.log");
    ASSERT_EQ(r.exitCode(), 0) << r.out;
    const std::string one = readAll(dir / "one.png");
    EXPECT_GT(one.size(), 100u);
    EXPECT_TRUE(readAll(dir / "mpi.png") == one) << "the sheets differ";
    for (int i = 0; i < 4; ++i) {
        const std::string cell = std::string("-").append(std::to_string(i)).append(".exr");
        EXPECT_TRUE(readAll(dir / ("mpi" + cell)) == readAll(dir / ("one" + cell))) << cell << " differs";
    }
    fs::remove_all(dir);
}

// Rank 1 dies by SIGKILL after sending its first tile (CZ_MPI_TEST_KILL), while
// the second job rank 0 queued at it is still to do: the job fails, names rank
// 1, writes nothing and keeps an earlier output; a run after it writes the
// output as one process would.
TEST(Mpi, KilledRankFailsTheJobAndLeavesNoOutput) {
    SKIP_WITHOUT_MPI();
    const fs::path dir = freshDir("fault");
    const fs::path logs = freshDir("fault_logs");
    const fs::path out = dir / "out.exr";
    const std::string cmd = mpirun(2) + render("default", out, 1) + " --mpi";
    const std::string killed = mpirun(2, "-x CZ_MPI_TEST_KILL=1:1") + render("default", out, 1) + " --mpi";

    Outcome r = run(killed, logs / "killed.log");
    EXPECT_NE(r.exitCode(), 0) << r.out;
    EXPECT_NE(r.out.find("rank 1"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("signal 9"), std::string::npos) << r.out;
    EXPECT_TRUE(fs::is_empty(dir)) << "a failed job left files in " << dir;

    r = run(cmd, logs / "ok.log");
    ASSERT_EQ(r.exitCode(), 0) << r.out;
    const std::string exr = readAll(out), png = readAll(dir / "out.png");
    r = run(render("default", dir / "one.exr", 1), logs / "one.log");
    ASSERT_EQ(r.exitCode(), 0) << r.out;
    EXPECT_TRUE(exr == readAll(dir / "one.exr"));

    // A failed job over an existing output leaves it as it was, and nothing else.
    r = run(killed, logs / "killed.log");
    EXPECT_NE(r.exitCode(), 0) << r.out;
    EXPECT_TRUE(readAll(out) == exr);
    EXPECT_TRUE(readAll(dir / "out.png") == png);
    size_t files = 0;
    for (const auto& e : fs::directory_iterator(dir)) files += e.is_regular_file();
    EXPECT_EQ(files, 4u);  // out.exr, out.png, one.exr, one.png
    fs::remove_all(dir);
    fs::remove_all(logs);
}

// Without MPI in the build, --mpi is refused with exit 2 and says why.
TEST(Mpi, RefusedWithoutMpi) {
    if (cz::mpiAvailable()) GTEST_SKIP() << "this build has MPI";
    const fs::path dir = freshDir("none");
    const Outcome r = run(render("default", dir / "out.exr", 1) + " --mpi", dir / "log");
    EXPECT_EQ(r.exitCode(), 2);
    EXPECT_NE(r.out.find("cezanne: error: --mpi: this build of cezanne has no MPI"), std::string::npos) << r.out;
    EXPECT_FALSE(fs::exists(dir / "out.exr"));
    fs::remove_all(dir);
}
