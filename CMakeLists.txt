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
# EXR and PNG outputs: OpenEXR and libpng, small and quick to load.
find_package(OpenEXR 3 REQUIRED)
find_package(PNG REQUIRED)
# OpenImageIO's CMake config names /usr/include/opencv4 and fails without OpenCV:
# take it through pkg-config instead.
find_package(PkgConfig REQUIRED)
pkg_check_modules(OIIO REQUIRED IMPORTED_TARGET OpenImageIO)

# One library per pipeline stage would be tidy but slow to link on 2 cores;
# one core library holds every stage, each in its own folder. It does not link
# OpenImageIO: loading OIIO's ~250 libraries took 0.4 s of every process.
file(GLOB_RECURSE CZ_LIB_SOURCES CONFIGURE_DEPENDS src/*.cpp)
list(FILTER CZ_LIB_SOURCES EXCLUDE REGEX ".*/src/cli/main\\.cpp$")
list(FILTER CZ_LIB_SOURCES EXCLUDE REGEX ".*/src/oiio/.*")
add_library(cezanne_core STATIC ${CZ_LIB_SOURCES})
target_include_directories(cezanne_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(cezanne_core PUBLIC
  embree TBB::tbb glm::glm tomlplusplus::tomlplusplus CLI11::CLI11 assimp::assimp
  OpenEXR::OpenEXR PNG::PNG Threads::Threads nlohmann_json::nlohmann_json ${CMAKE_DL_LIBS})

# What needs OIIO's breadth (compare's colour metrics, paint's kernels) is a plugin
# the core loads on first use from the executable's folder (src/image/oiio_plugin.cpp).
add_library(cezanne_oiio MODULE src/oiio/plugin.cpp)
target_include_directories(cezanne_oiio PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(cezanne_oiio PRIVATE PkgConfig::OIIO)
set_target_properties(cezanne_oiio PROPERTIES PREFIX "lib" OUTPUT_NAME cezanne_oiio
  LIBRARY_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})

add_executable(cezanne src/cli/main.cpp)
target_link_libraries(cezanne PRIVATE cezanne_core)
add_dependencies(cezanne cezanne_oiio)

if(CZ_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  file(GLOB CZ_TEST_SOURCES CONFIGURE_DEPENDS tests/*_test.cpp)
  # Tests that read files with OIIO itself (an independent reader) get their own
  # binary: ctest runs every test in a process of its own, and only these pay for
  # loading OIIO. The rest load the plugin only where they compare or paint.
  set(CZ_OIIO_TEST_SOURCES
    ${CMAKE_CURRENT_SOURCE_DIR}/tests/exr_test.cpp
    ${CMAKE_CURRENT_SOURCE_DIR}/tests/compare_test.cpp)
  list(REMOVE_ITEM CZ_TEST_SOURCES ${CZ_OIIO_TEST_SOURCES})
  include(GoogleTest)
  foreach(t cezanne_tests cezanne_oiio_tests)
    if(t STREQUAL cezanne_tests)
      add_executable(${t} ${CZ_TEST_SOURCES})
    else()
      add_executable(${t} ${CZ_OIIO_TEST_SOURCES})
      target_link_libraries(${t} PRIVATE PkgConfig::OIIO)
    endif()
    target_link_libraries(${t} PRIVATE cezanne_core GTest::gtest GTest::gtest_main)
    target_compile_definitions(${t} PRIVATE
      CZ_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}"
      CZ_BINARY="$<TARGET_FILE:cezanne>")
    add_dependencies(${t} cezanne cezanne_oiio)
    gtest_discover_tests(${t} DISCOVERY_TIMEOUT 60
      WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
  endforeach()
endif()

if(CZ_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  file(GLOB CZ_BENCH_SOURCES CONFIGURE_DEPENDS bench/*_bench.cpp)
  if(CZ_BENCH_SOURCES)
    add_executable(cezanne_bench ${CZ_BENCH_SOURCES})
    target_link_libraries(cezanne_bench PRIVATE cezanne_core benchmark::benchmark benchmark::benchmark_main)
  endif()
endif()
