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
option(CZ_BUILD_PYTHON "Build the Python module cezanne where pybind11 is found" ON)
option(CZ_MPI "Build `render --mpi` when MPI (Open MPI) is found" ON)
option(CZ_FUZZ "Build only the libFuzzer harnesses of fuzz/ (clang; see docs/fuzzing.md)" OFF)
option(CZ_FUZZ_EDIT "With clang and CZ_SANITIZE: also build the editor's harness fuzz_edit, which needs the whole library (docs/fuzzing.md)" OFF)

add_compile_options(-Wall -Wextra)
if(CZ_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()
if(CZ_FUZZ_EDIT AND NOT CZ_FUZZ)
  if(NOT CZ_SANITIZE OR NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "CZ_FUZZ_EDIT needs clang (CXX=clang++) and -DCZ_SANITIZE=ON")
  endif()
  # Coverage for libFuzzer in every source; the fuzzer's main only in fuzz_edit.
  add_compile_options(-fsanitize=fuzzer-no-link)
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
# The editor (src/edit/): cpp-httplib (header only) for its server.
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)

if(CZ_FUZZ)
  add_subdirectory(fuzz)
  return()
endif()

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

# MPI is optional: without it `--mpi` says this build has none (docs/mpi.md).
# Only the C API is used, from C++ (the C++ bindings are skipped).
if(CZ_MPI)
  set(MPI_CXX_SKIP_MPICXX ON)
  find_package(MPI COMPONENTS CXX)
endif()
if(MPI_CXX_FOUND)
  target_link_libraries(cezanne_core PUBLIC MPI::MPI_CXX)
  target_compile_definitions(cezanne_core PRIVATE CZ_HAVE_MPI)
  message(STATUS "cezanne: MPI on (${MPI_CXX_LIBRARIES})")
else()
  message(STATUS "cezanne: MPI off: `render --mpi` will refuse")
endif()
# The editor's page (src/edit/web/), embedded at build time.
file(GLOB CZ_WEB_FILES CONFIGURE_DEPENDS src/edit/web/*)
list(JOIN CZ_WEB_FILES "|" CZ_WEB_FILES_JOINED)
set(CZ_WEB_CPP ${CMAKE_CURRENT_BINARY_DIR}/generated/web_assets.cpp)
add_custom_command(OUTPUT ${CZ_WEB_CPP}
  COMMAND ${CMAKE_COMMAND} -DOUT=${CZ_WEB_CPP} -DFILES=${CZ_WEB_FILES_JOINED}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/embed_web.cmake
  DEPENDS ${CZ_WEB_FILES} ${CMAKE_CURRENT_SOURCE_DIR}/cmake/embed_web.cmake
  COMMENT "Embedding the editor page" VERBATIM)
target_sources(cezanne_core PRIVATE ${CZ_WEB_CPP})
target_link_libraries(cezanne_core PUBLIC PkgConfig::HTTPLIB)

add_executable(cezanne src/cli/main.cpp)
target_link_libraries(cezanne PRIVATE cezanne_core)
add_dependencies(cezanne cezanne_oiio)

if(CZ_FUZZ_EDIT AND NOT CZ_FUZZ)
  # Every harness, against the whole sanitized library: one build serves the suite
  # under the sanitizers and the long fuzz runs (scripts/fuzz.sh, docs/fuzzing.md).
  add_executable(fuzz_edit fuzz/fuzz_edit.cpp)
  add_executable(fuzz_scene fuzz/fuzz_scene.cpp)
  add_executable(fuzz_obj fuzz/fuzz_mesh.cpp)
  target_compile_definitions(fuzz_obj PRIVATE CZ_MESH_HINT="obj")
  add_executable(fuzz_ply fuzz/fuzz_mesh.cpp)
  target_compile_definitions(fuzz_ply PRIVATE CZ_MESH_HINT="ply")
  add_executable(fuzz_exr fuzz/fuzz_exr.cpp)
  foreach(h edit scene obj ply exr)
    target_link_libraries(fuzz_${h} PRIVATE cezanne_core)
    target_link_options(fuzz_${h} PRIVATE -fsanitize=fuzzer)
  endforeach()
endif()

# The Python module (python/): build/python/cezanne/ holds the package, its
# extension linked against the same core library (which must then be
# position-independent). Built against Debian's Python (/usr/bin/python3) unless
# Python_EXECUTABLE says otherwise.
set(CZ_PYTHON_MODULE OFF)
if(CZ_BUILD_PYTHON)
  if(NOT DEFINED Python_EXECUTABLE AND EXISTS /usr/bin/python3)
    set(Python_EXECUTABLE /usr/bin/python3)
  endif()
  find_package(Python 3 QUIET COMPONENTS Interpreter Development.Module)
  if(Python_FOUND)
    set(PYBIND11_FINDPYTHON ON)
    find_package(pybind11 CONFIG QUIET)
  endif()
  if(Python_FOUND AND pybind11_FOUND)
    set(CZ_PYTHON_MODULE ON)
  else()
    message(STATUS "cezanne: no pybind11 or Python headers, the Python module is not built")
  endif()
endif()
if(CZ_PYTHON_MODULE)
  set_target_properties(cezanne_core PROPERTIES POSITION_INDEPENDENT_CODE ON)
  set(CZ_PYTHON_DIR ${CMAKE_CURRENT_BINARY_DIR}/python)
  pybind11_add_module(cezanne_python NO_EXTRAS python/cezanne_module.cpp)
  target_link_libraries(cezanne_python PRIVATE cezanne_core)
  set_target_properties(cezanne_python PROPERTIES OUTPUT_NAME _cezanne
    LIBRARY_OUTPUT_DIRECTORY ${CZ_PYTHON_DIR}/cezanne)
  add_custom_command(OUTPUT ${CZ_PYTHON_DIR}/cezanne/__init__.py
    COMMAND ${CMAKE_COMMAND} -E copy
      ${CMAKE_CURRENT_SOURCE_DIR}/python/cezanne/__init__.py ${CZ_PYTHON_DIR}/cezanne/__init__.py
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/python/cezanne/__init__.py)
  add_custom_target(cezanne_python_package ALL DEPENDS ${CZ_PYTHON_DIR}/cezanne/__init__.py)
  add_dependencies(cezanne_python cezanne_python_package)
endif()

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
  if(CZ_PYTHON_MODULE)
    # The pytest suite, in one process: the module against the CLI's outputs.
    add_test(NAME python COMMAND ${Python_EXECUTABLE} -m pytest -q -p no:cacheprovider
      ${CMAKE_CURRENT_SOURCE_DIR}/tests/python)
    set_tests_properties(python PROPERTIES WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}
      ENVIRONMENT "PYTHONPATH=${CZ_PYTHON_DIR};CZ_BINARY=$<TARGET_FILE:cezanne>;CZ_SOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR}")
    add_dependencies(cezanne_tests cezanne_python)
  endif()
  # The editor in headless Chromium; SKIP (77) where Chromium is not installed.
  add_test(NAME EditorBrowser COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/tests/editor_browser_test.py
           $<TARGET_FILE:cezanne> ${CMAKE_CURRENT_SOURCE_DIR})
  set_tests_properties(EditorBrowser PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300
    ENVIRONMENT "CZ_EDITOR_SHOTS=${CMAKE_CURRENT_BINARY_DIR}/editor-shots")
endif()

if(CZ_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  file(GLOB CZ_BENCH_SOURCES CONFIGURE_DEPENDS bench/*_bench.cpp)
  if(CZ_BENCH_SOURCES)
    add_executable(cezanne_bench ${CZ_BENCH_SOURCES})
    target_link_libraries(cezanne_bench PRIVATE cezanne_core benchmark::benchmark benchmark::benchmark_main)
  endif()
endif()
