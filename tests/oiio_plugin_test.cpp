// Start-up: OpenImageIO is loaded only through the plugin, only by what needs it,
// and a missing plugin gives one clear error where it is needed and none elsewhere.
#include "cezanne/image/oiio_plugin.h"
#include "cezanne/paint/reference.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

#include <sys/wait.h>
#include <unistd.h>

namespace fs = std::filesystem;

namespace {

bool mapped(const std::string& library) {
    std::ifstream maps("/proc/self/maps");
    const std::string text{std::istreambuf_iterator<char>(maps), std::istreambuf_iterator<char>()};
    return text.find(library) != std::string::npos;
}

int shell(const std::string& cmd) {
    const int status = std::system(cmd.c_str());
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

std::string readBytes(const fs::path& p) {
    std::ifstream f(p, std::ios::binary);
    return {std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>()};
}

}  // namespace

// This test binary links the core only: OIIO comes in with the first kernel asked for.
TEST(OiioPlugin, LoadsOnFirstUseOnly) {
    if (cz::oiioLoaded()) GTEST_SKIP() << "another test in this process loaded it first";
    EXPECT_FALSE(mapped("libOpenImageIO"));
    const std::vector<float> taps = cz::oiioGaussianTaps(2.0);
    EXPECT_EQ(taps.size() % 2, 1u);
    EXPECT_TRUE(cz::oiioLoaded());
    EXPECT_TRUE(mapped("libOpenImageIO"));
    EXPECT_TRUE(mapped("libcezanne_oiio.so"));
}

// With the plugin gone, render, render --paint and paint still work, and compare
// fails with exit 1 and one line naming the plugin's path.
TEST(OiioPlugin, MissingPluginIsAClearErrorOnlyWhereNeeded) {
    const fs::path dir = fs::temp_directory_path() / ("cz_plugin_" + std::to_string(::getpid()));
    fs::create_directories(dir);
    const std::string env = "CEZANNE_OIIO_PLUGIN=" + (dir / "gone.so").string() + " ";
    const std::string bin = CZ_BINARY;
    const std::string scene = std::string(CZ_SOURCE_DIR) + "/scenes/default.toml";
    const std::string out = (dir / "a.exr").string();
    ASSERT_EQ(shell(env + bin + " render " + scene + " --width 16 --height 12 --quiet -o " + out), 0);
    EXPECT_EQ(shell(env + bin + " render " + scene + " --width 16 --height 12 --paint --quiet -o " +
                    (dir / "p.exr").string()),
              0);
    EXPECT_TRUE(fs::exists(dir / "p.paint.png"));
    EXPECT_EQ(shell(env + bin + " paint " + out + " --quiet -o " + (dir / "q.png").string()), 0);
    EXPECT_TRUE(fs::exists(dir / "q.exr"));
    const std::string err = (dir / "err.txt").string();
    EXPECT_EQ(shell(env + bin + " compare " + out + " " + out + " --quiet 2>" + err), 1);
    const std::string msg = readBytes(err);
    EXPECT_NE(msg.find("cannot load the OpenImageIO plugin '" + (dir / "gone.so").string() + "'"),
              std::string::npos)
        << msg;
    EXPECT_EQ(std::count(msg.begin(), msg.end(), '\n'), 1) << msg;
    // And with it in place (beside the executable), compare works.
    EXPECT_EQ(shell(bin + " compare " + out + " " + out + " --quiet"), 0);
    fs::remove_all(dir);
}
