cmake_minimum_required(VERSION 3.20)
project(cezanne VERSION 0.1 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(CZ_SANITIZE "Build with AddressSanitizer and UBSan" OFF)
option(CZ_BUILD_TESTS "Build the GoogleTest suite" ON)
option(CZ_BUILD_BENCH "Build the Google Benchmark micro-benchmarks" ON)
option(CZ_FUZZ "Build only the libFuzzer harnesses of fuzz/ (clang; see docs/fuzzing.md)" OFF)

add_compile_options(-Wall -Wextra)
if(CZ_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(embree 3 REQUIRED)
find_package(TBB REQUIRED)
find_package(glm REQUIRED)
find_package(tomlplusplus REQUIRED)
find_package(CLI11 REQUIRED)
find_package(assimp REQUIRED)
find_package(Threads REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
# OpenImageIO's CMake config names /usr/include/opencv4 and fails without OpenCV:
# take it through pkg-config instead.
find_package(PkgConfig REQUIRED)
pkg_check_modules(OIIO REQUIRED IMPORTED_TARGET OpenImageIO)

if(CZ_FUZZ)
  add_subdirectory(fuzz)
  return()
endif()

# One library per pipeline stage would be tidy but slow to link on 2 cores;
# one core library holds every stage, each in its own folder.
file(GLOB_RECURSE CZ_LIB_SOURCES CONFIGURE_DEPENDS src/*.cpp)
list(FILTER CZ_LIB_SOURCES EXCLUDE REGEX ".*/src/cli/main\\.cpp$")
add_library(cezanne_core STATIC ${CZ_LIB_SOURCES})
target_include_directories(cezanne_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(cezanne_core PUBLIC
  embree TBB::tbb glm::glm tomlplusplus::tomlplusplus CLI11::CLI11 assimp::assimp
  PkgConfig::OIIO Threads::Threads nlohmann_json::nlohmann_json)

add_executable(cezanne src/cli/main.cpp)
target_link_libraries(cezanne PRIVATE cezanne_core)

if(CZ_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  file(GLOB CZ_TEST_SOURCES CONFIGURE_DEPENDS tests/*_test.cpp)
  add_executable(cezanne_tests ${CZ_TEST_SOURCES})
  target_link_libraries(cezanne_tests PRIVATE cezanne_core GTest::gtest GTest::gtest_main)
  target_compile_definitions(cezanne_tests PRIVATE
    CZ_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}"
    CZ_BINARY="$<TARGET_FILE:cezanne>")
  add_dependencies(cezanne_tests cezanne)
  include(GoogleTest)
  gtest_discover_tests(cezanne_tests DISCOVERY_TIMEOUT 60
    WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
endif()

if(CZ_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  file(GLOB CZ_BENCH_SOURCES CONFIGURE_DEPENDS bench/*_bench.cpp)
  if(CZ_BENCH_SOURCES)
    add_executable(cezanne_bench ${CZ_BENCH_SOURCES})
    target_link_libraries(cezanne_bench PRIVATE cezanne_core benchmark::benchmark benchmark::benchmark_main)
  endif()
endif()
