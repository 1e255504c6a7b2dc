// The limits of docs/limits.md: nesting counted on the raw text (strings and
// comments do not count), [limits] raising and lowering them, the memory estimate,
// and the command line's number checks.
#include "cezanne/cli/validators.h"
#include "cezanne/common/error.h"
#include "cezanne/common/limits.h"
#include "cezanne/scene/parse.h"

#include <gtest/gtest.h>

#include <string>

namespace {

const std::string kCam = "[camera]\neye = [0, 0, 5]\nlook_at = [0, 0, 0]\n";

cz::Scene parse(const std::string& text) { return cz::parseScene(text, "t.toml", "."); }

std::string errorOf(const std::string& text) {
    try {
        parse(text);
    } catch (const cz::InputError& e) {
        return e.what();
    }
    return "";
}

std::string repeat(const std::string& s, int n) {
    std::string out;
    for (int i = 0; i < n; ++i) out += s;
    return out;
}

}  // namespace

TEST(Nesting, BracketsAndDotsInStringsAndCommentsDoNotCount) {
    const std::string deep = repeat("[", 200) + repeat(".", 200) + repeat("{", 200);
    EXPECT_EQ(errorOf(kCam + "# " + deep + "\n[[object]]\nshape = \"sphere\"\nname = \"" + deep +
                      "\"\n"),
              "");
    EXPECT_EQ(errorOf(kCam + "x = '''\n" + deep + "\n'''\ny = \"\"\"" + deep + "\\\"\"\"\"\n"), "");
}

TEST(Nesting, ThirtyTwoLevelsPassAndThirtyThreeAreRefused) {
    // `x` sits in [camera]: camera.x is two levels, each array one more.
    EXPECT_EQ(errorOf(kCam + "x = " + repeat("[", 30) + repeat("]", 30) + "\n"), "");
    EXPECT_NE(errorOf(kCam + "x = " + repeat("[", 31) + repeat("]", 31) + "\n")
                  .find("t.toml:4: an array nested 33 levels deep: expected at most 32"),
              std::string::npos);
    // A header's segments add to the dotted key and the inline tables under it.
    const std::string header = "[" + repeat("a.", 29) + "a]\n";  // 30 levels
    EXPECT_EQ(errorOf(kCam + header + "b.c = 1\n"), "");
    EXPECT_NE(errorOf(kCam + header + "b.c = { d = 1 }\n").find("nested 33 levels"),
              std::string::npos);
    // Multi-line arrays keep their depth across lines.
    EXPECT_NE(errorOf(kCam + "x = " + repeat("[\n", 40) + repeat("]\n", 40)).find("nested 33"),
              std::string::npos);
}

TEST(Limits, ScenesRaiseAndLowerTheInstanceLimit) {
    const std::string obj = "[[object]]\nshape = \"sphere\"\nrepeat = { count = [200, 100, 100] }\n";
    EXPECT_NE(errorOf(kCam + obj).find("max_instances = 1000000"), std::string::npos);
    EXPECT_EQ(parse("[limits]\nmax_instances = 2000000\n" + kCam + obj).limits.maxInstances, 2000000);
    EXPECT_NE(errorOf("[limits]\nmax_instances = 3\n" + kCam + repeat("[[object]]\nshape = \"sphere\"\n", 4))
                  .find("object[3]"),
              std::string::npos);
}

TEST(Limits, MemoryEstimateCountsImageAndSamplesAndNamesTheOverride) {
    cz::setDefaultMemoryLimit(64.0 * (1 << 20));  // 64 MiB
    // 1000 x 1000 x (64 + 16) = 80 MB: over; at 500 x 500 it fits.
    EXPECT_NE(errorOf("[image]\nwidth = 1000\nheight = 1000\n" + kCam).find("key 'image.width'"),
              std::string::npos);
    cz::Scene s = parse("[image]\nwidth = 500\nheight = 500\n" + kCam);
    EXPECT_NO_THROW(cz::checkMemory(s, "--spp 1"));
    s.image.spp = 100;  // 500 x 500 x 1664 bytes = 416 MB
    try {
        cz::checkMemory(s, "--spp 100");
        ADD_FAILURE() << "expected a refusal";
    } catch (const cz::InputError& e) {
        EXPECT_EQ(std::string(e.what()).rfind("--spp 100: 500 x 500 pixels at 100 spp need about", 0), 0u)
            << e.what();
    }
    // The scene raises it where it means to.
    EXPECT_NO_THROW(parse("[limits]\nmax_memory_gb = 0.5\n[image]\nwidth = 1000\nheight = 1000\n" + kCam));
    cz::setDefaultMemoryLimit(0.0);
}

TEST(CliValidators, RefuseNanAndPrintReadableBounds) {
    auto run = [](const CLI::Validator& v, std::string text) { return v(text); };
    EXPECT_EQ(run(cz::positiveNumber(), "0.5"), "");
    EXPECT_EQ(run(cz::positiveNumber(), "nan"), "expected a number > 0 (finite), got 'nan'");
    EXPECT_EQ(run(cz::positiveNumber(), "0"), "expected a number > 0, got '0'");
    EXPECT_EQ(run(cz::nonNegativeNumber(), "-inf"), "expected a number >= 0 (finite), got '-inf'");
    EXPECT_EQ(run(cz::numberIn(0, cz::Bound::Open, 1, cz::Bound::Closed), "2"),
              "expected a number in (0, 1], got '2'");
    EXPECT_EQ(run(cz::positiveInt(), "abc"), "'abc' is not a number: expected an integer >= 1");
    EXPECT_EQ(run(cz::positiveInt(), "2.5"), "'2.5' is not an integer: expected an integer >= 1");
    EXPECT_EQ(run(cz::seedValue(), "-1"), "expected an integer >= 0, got '-1'");
    EXPECT_EQ(run(cz::seedValue(), "9223372036854775807"), "");
    EXPECT_LT(run(cz::positiveNumber(), "-1e308").size(), 60u);  // no 309-digit bound
}
