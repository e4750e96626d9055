cmake_minimum_required(VERSION 3.18)
project(ipsph VERSION 0.1.0 LANGUAGES CXX)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)

option(IPSPH_WARNINGS_AS_ERRORS "Treat compiler warnings as errors (CI turns it on)" OFF)
option(IPSPH_BUILD_TESTS "Build the GoogleTest suites" ON)
option(IPSPH_BUILD_BENCH "Build the Google Benchmark targets" ON)
option(IPSPH_BUILD_FUZZ "Build the libFuzzer target fuzz_scene (clang only; docs/testing.md)" OFF)

# The fuzz build instruments every library it links (coverage for libFuzzer, AddressSanitizer),
# so the flags are set before any target is defined.
if(IPSPH_BUILD_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "IPSPH_BUILD_FUZZ needs clang (libFuzzer): configure with "
                        "-DCMAKE_CXX_COMPILER=clang++")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link,address -fno-omit-frame-pointer -g)
  add_link_options(-fsanitize=address)
endif()

find_package(OpenMP REQUIRED COMPONENTS CXX)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(CHOLMOD REQUIRED)
# The iterative Newton step (optim/pcg_step.hpp): hypre's BoomerAMG, an MPI library. The C++
# bindings of MPI are not used (and deprecated).
set(MPI_CXX_SKIP_MPICXX ON)
find_package(MPI REQUIRED COMPONENTS CXX)
find_package(HYPRE REQUIRED)
find_package(NLopt CONFIG REQUIRED)
if(TARGET NLopt::nlopt)
  set(IPSPH_NLOPT_TARGET NLopt::nlopt)
else()
  set(IPSPH_NLOPT_TARGET NLopt::nlopt_cxx)
endif()
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)

# Which BLAS CHOLMOD runs on is decided at run time by the libblas.so.3 alternative; the
# summary reports it (see app/blas_info.cpp).

# The layering (docs/design.md §7): a module may include only the modules it lists. Checked at
# configure time and by the `layering` test (an include scan: every module shares the repo
# root as include root, so the check cannot be left to the linker).
include(ipsph_layering)
ipsph_check_layering(${CMAKE_CURRENT_SOURCE_DIR} IPSPH_LAYERING_ERRORS)
if(IPSPH_LAYERING_ERRORS)
  message(FATAL_ERROR "Forbidden includes (docs/design.md §7):\n${IPSPH_LAYERING_ERRORS}")
endif()

# Warnings for our own code; GCC 12 reports false maybe-uninitialized warnings inside Eigen
# fixed-size expressions, a flag other compilers do not know.
add_library(ipsph_warnings INTERFACE)
target_compile_options(ipsph_warnings INTERFACE -Wall -Wextra -Wno-unknown-pragmas
  $<$<CXX_COMPILER_ID:GNU>:-Wno-maybe-uninitialized>
  $<$<BOOL:${IPSPH_WARNINGS_AS_ERRORS}>:-Werror>)

# ipsph_module(NAME [SOURCES_FROM dir...] DEPENDS targets...): one library per folder.
function(ipsph_module name)
  cmake_parse_arguments(M "" "" "DIRS;DEPENDS" ${ARGN})
  set(sources)
  foreach(dir ${M_DIRS})
    file(GLOB_RECURSE found CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/*.cpp)
    list(APPEND sources ${found})
  endforeach()
  list(REMOVE_ITEM sources ${CMAKE_CURRENT_SOURCE_DIR}/app/main.cpp)
  if(sources)
    add_library(${name} STATIC ${sources})
    target_include_directories(${name} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
    target_link_libraries(${name} PUBLIC ${M_DEPENDS} PRIVATE ipsph_warnings)
  else()
    add_library(${name} INTERFACE)
    target_include_directories(${name} INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})
    target_link_libraries(${name} INTERFACE ${M_DEPENDS})
  endif()
endfunction()

ipsph_module(ipsph_common DIRS common DEPENDS Eigen3::Eigen)
ipsph_module(ipsph_sph DIRS sph DEPENDS Eigen3::Eigen OpenMP::OpenMP_CXX)
ipsph_module(ipsph_energy DIRS energy DEPENDS ipsph_sph ipsph_common)
ipsph_module(ipsph_optim DIRS optim DEPENDS ipsph_common CHOLMOD::CHOLMOD ${IPSPH_NLOPT_TARGET}
             OpenMP::OpenMP_CXX HYPRE::HYPRE ${CMAKE_DL_LIBS})
ipsph_module(ipsph_scenes DIRS scenes DEPENDS ipsph_sph nlohmann_json::nlohmann_json)
ipsph_module(ipsph_solvers DIRS solvers DEPENDS ipsph_energy ipsph_optim ipsph_scenes ipsph_sph)
ipsph_module(ipsph_app DIRS app DEPENDS ipsph_solvers ipsph_scenes nlohmann_json::nlohmann_json)
target_compile_definitions(ipsph_app PUBLIC
  IPSPH_VERSION="${PROJECT_VERSION}"
  IPSPH_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}")

add_executable(ipsph app/main.cpp)
target_link_libraries(ipsph PRIVATE ipsph_app CLI11::CLI11 ipsph_warnings)

if(IPSPH_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  file(GLOB IPSPH_TEST_SOURCES CONFIGURE_DEPENDS tests/*.cpp)
  add_executable(ipsph_tests ${IPSPH_TEST_SOURCES})
  target_link_libraries(ipsph_tests PRIVATE ipsph_app GTest::gtest ipsph_warnings)
  target_compile_definitions(ipsph_tests PRIVATE IPSPH_BINARY="$<TARGET_FILE:ipsph>")
  add_dependencies(ipsph_tests ipsph)
  include(GoogleTest)
  gtest_discover_tests(ipsph_tests WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}
                       PROPERTIES ENVIRONMENT "OMP_NUM_THREADS=2" DISCOVERY_TIMEOUT 60)
  # The layering check on the tree, and proof that it catches a forbidden include.
  add_test(NAME layering COMMAND ${CMAKE_COMMAND} -DROOT=${CMAKE_CURRENT_SOURCE_DIR}
           -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/check_layering.cmake)
  add_test(NAME layering_detects_forbidden_include COMMAND ${CMAKE_COMMAND}
           -DROOT=${CMAKE_CURRENT_SOURCE_DIR}/tests/layering_violation
           -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/check_layering.cmake)
  set_tests_properties(layering_detects_forbidden_include PROPERTIES
                       PASS_REGULAR_EXPRESSION "optim/uses_energy.hpp includes \"energy/")
  # No function over 80 lines, no source file over 600, in the modules (tests aside).
  find_package(Python3 COMPONENTS Interpreter)
  if(Python3_Interpreter_FOUND)
    add_test(NAME code_size COMMAND ${Python3_EXECUTABLE}
             ${CMAKE_CURRENT_SOURCE_DIR}/tools/check_code_size.py ${CMAKE_CURRENT_SOURCE_DIR})
  endif()
endif()

# Fuzzing the scene parser and the --set path (docs/testing.md). The replay tool runs the seed
# corpus and saved crash inputs through the same entry point under any compiler.
set(IPSPH_FUZZ_SEEDS ${CMAKE_CURRENT_BINARY_DIR}/fuzz_seeds)
file(GLOB IPSPH_SHIPPED_SCENES ${CMAKE_CURRENT_SOURCE_DIR}/scenes/*.json)
file(COPY ${IPSPH_SHIPPED_SCENES} DESTINATION ${IPSPH_FUZZ_SEEDS})
if(IPSPH_BUILD_TESTS OR IPSPH_BUILD_FUZZ)
  enable_testing()
  add_executable(ipsph_fuzz_replay fuzz/replay_main.cpp fuzz/fuzz_scene_input.cpp)
  target_link_libraries(ipsph_fuzz_replay PRIVATE ipsph_scenes ipsph_warnings)
  add_test(NAME fuzz_replay COMMAND ipsph_fuzz_replay ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/corpus
           ${IPSPH_FUZZ_SEEDS})
endif()
if(IPSPH_BUILD_FUZZ)
  add_executable(fuzz_scene fuzz/fuzz_scene.cpp fuzz/fuzz_scene_input.cpp)
  target_link_libraries(fuzz_scene PRIVATE ipsph_scenes ipsph_warnings)
  target_link_options(fuzz_scene PRIVATE -fsanitize=fuzzer,address)
  # A bounded run: new inputs go to a scratch folder, the committed corpus stays as it is.
  set(IPSPH_FUZZ_SCRATCH ${CMAKE_CURRENT_BINARY_DIR}/fuzz_corpus)
  file(MAKE_DIRECTORY ${IPSPH_FUZZ_SCRATCH})
  add_test(NAME fuzz_scene_bounded
           COMMAND fuzz_scene -runs=20000 -max_total_time=60 -timeout=10 -rss_limit_mb=2048
                   -artifact_prefix=${CMAKE_CURRENT_BINARY_DIR}/ ${IPSPH_FUZZ_SCRATCH}
                   ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/corpus ${IPSPH_FUZZ_SEEDS})
endif()

if(IPSPH_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  file(GLOB IPSPH_BENCH_SOURCES CONFIGURE_DEPENDS bench/*.cpp)
  if(IPSPH_BENCH_SOURCES)
    add_executable(ipsph_bench ${IPSPH_BENCH_SOURCES})
    target_link_libraries(ipsph_bench PRIVATE ipsph_app benchmark::benchmark
                          ipsph_warnings)
  endif()
endif()
