# The libFuzzer harnesses (docs/fuzzing.md): configured on their own with clang and
# -DCZ_FUZZ=ON (scripts/fuzz.sh does it in build-fuzz/), from only the sources they
# reach, under AddressSanitizer and UBSan.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "CZ_FUZZ needs clang (CXX=clang++), not ${CMAKE_CXX_COMPILER_ID}")
endif()

set(CZ_FUZZ_SANITIZE -fsanitize=address,undefined -fno-sanitize-recover=undefined
    -fno-omit-frame-pointer)
set(CZ_ROOT ${CMAKE_CURRENT_SOURCE_DIR}/..)
add_library(cezanne_fuzz_core STATIC
  ${CZ_ROOT}/src/common/error.cpp
  ${CZ_ROOT}/src/common/frame_buffer.cpp
  ${CZ_ROOT}/src/common/limits.cpp
  ${CZ_ROOT}/src/scene/parse.cpp
  ${CZ_ROOT}/src/scene/resolve.cpp
  ${CZ_ROOT}/src/scene/shapes.cpp
  ${CZ_ROOT}/src/scene/mesh_file.cpp
  ${CZ_ROOT}/src/scene/ply_reader.cpp
  ${CZ_ROOT}/src/projection/projection.cpp
  ${CZ_ROOT}/src/projection/surface.cpp
  ${CZ_ROOT}/src/common/output_files.cpp
  ${CZ_ROOT}/src/image/exr.cpp
  ${CZ_ROOT}/src/image/cryptomatte.cpp
  ${CZ_ROOT}/src/image/oiio_plugin.cpp
  ${CZ_ROOT}/src/image/render_input.cpp
  ${CZ_ROOT}/src/image/compare.cpp)
target_include_directories(cezanne_fuzz_core PUBLIC ${CZ_ROOT}/include)
# Coverage instrumentation for the library, the fuzzer's main only in the harnesses.
target_compile_options(cezanne_fuzz_core PUBLIC ${CZ_FUZZ_SANITIZE} -fsanitize=fuzzer-no-link)
target_link_options(cezanne_fuzz_core PUBLIC ${CZ_FUZZ_SANITIZE})
target_link_libraries(cezanne_fuzz_core PUBLIC
  TBB::tbb glm::glm tomlplusplus::tomlplusplus assimp::assimp OpenEXR::OpenEXR PNG::PNG
  Threads::Threads nlohmann_json::nlohmann_json ${CMAKE_DL_LIBS})

function(cz_fuzzer name source)
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE cezanne_fuzz_core)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
endfunction()

cz_fuzzer(fuzz_scene fuzz_scene.cpp)
cz_fuzzer(fuzz_obj fuzz_mesh.cpp)
target_compile_definitions(fuzz_obj PRIVATE CZ_MESH_HINT="obj")
cz_fuzzer(fuzz_ply fuzz_mesh.cpp)
target_compile_definitions(fuzz_ply PRIVATE CZ_MESH_HINT="ply")
cz_fuzzer(fuzz_exr fuzz_exr.cpp)

# The regression inputs (fuzz/regressions/<harness>/) run through the same harness
# once each, without fuzzing: a crash found once stays fixed.
enable_testing()
foreach(h scene obj ply exr)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${h})
    add_test(NAME fuzz_regressions_${h}
             COMMAND fuzz_${h} -runs=0 ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${h})
  endif()
endforeach()

# The unit tests of the input code, against the same sanitized library: a quick
# ASan/UBSan run of what reads input (docs/testing.md), for when the whole
# suite's sanitizer build is too slow to wait for. Tests that run the cezanne
# binary run the release build's (CZ_ASAN_TESTS_BINARY).
find_package(GTest QUIET)
if(GTest_FOUND)
  set(CZ_ASAN_TESTS_BINARY ${CZ_ROOT}/build/cezanne CACHE FILEPATH "the cezanne binary the input tests run")
  add_executable(cezanne_input_tests
    ${CZ_ROOT}/src/cli/validators.cpp
    ${CZ_ROOT}/tests/parse_test.cpp ${CZ_ROOT}/tests/ply_reader_test.cpp
    ${CZ_ROOT}/tests/fuzz_regressions_test.cpp ${CZ_ROOT}/tests/shapes_test.cpp
    ${CZ_ROOT}/tests/projection_test.cpp ${CZ_ROOT}/tests/limits_test.cpp
    ${CZ_ROOT}/tests/output_files_test.cpp ${CZ_ROOT}/tests/cryptomatte_test.cpp)
  target_link_libraries(cezanne_input_tests PRIVATE cezanne_fuzz_core CLI11::CLI11 GTest::gtest GTest::gtest_main)
  target_compile_definitions(cezanne_input_tests PRIVATE
    CZ_SOURCE_DIR="${CZ_ROOT}" CZ_BINARY="${CZ_ASAN_TESTS_BINARY}")
  include(GoogleTest)
  gtest_discover_tests(cezanne_input_tests DISCOVERY_TIMEOUT 120)
endif()
