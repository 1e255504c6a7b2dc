// The test binary links and the executable answers --help.
#include <gtest/gtest.h>

#include <cstdlib>
#include <string>

TEST(Smoke, HelpExitsZero) {
    const std::string cmd = std::string(CZ_BINARY) + " --help > /dev/null";
    EXPECT_EQ(std::system(cmd.c_str()), 0);
}
