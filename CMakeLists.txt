cmake_minimum_required(VERSION 3.18)
project(ipsph VERSION 0.1.0 LANGUAGES CXX)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)

option(IPSPH_WARNINGS_AS_ERRORS "Treat compiler warnings as errors" ON)
option(IPSPH_BUILD_TESTS "Build the GoogleTest suites" ON)
option(IPSPH_BUILD_BENCH "Build the Google Benchmark targets" ON)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(CHOLMOD REQUIRED)
find_package(NLopt CONFIG REQUIRED)
if(TARGET NLopt::nlopt)
  set(IPSPH_NLOPT_TARGET NLopt::nlopt)
else()
  set(IPSPH_NLOPT_TARGET NLopt::nlopt_cxx)
endif()
find_package(OpenMP REQUIRED COMPONENTS CXX)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)

# Which BLAS CHOLMOD runs on is decided at run time by the libblas.so.3 alternative; the
# summary reports it (see app/blas_info.cpp).

file(GLOB IPSPH_CORE_SOURCES CONFIGURE_DEPENDS
  sph/*.cpp energy/*.cpp optim/*.cpp scenes/*.cpp app/*.cpp)
list(REMOVE_ITEM IPSPH_CORE_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/app/main.cpp)
add_library(ipsph_core STATIC ${IPSPH_CORE_SOURCES})
target_include_directories(ipsph_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(ipsph_core PUBLIC Eigen3::Eigen CHOLMOD::CHOLMOD ${IPSPH_NLOPT_TARGET}
                      OpenMP::OpenMP_CXX nlohmann_json::nlohmann_json)
target_compile_definitions(ipsph_core PUBLIC
  IPSPH_VERSION="${PROJECT_VERSION}"
  IPSPH_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
# GCC 12 reports false maybe-uninitialized warnings inside Eigen fixed-size expressions.
target_compile_options(ipsph_core PUBLIC -Wall -Wextra -Wno-unknown-pragmas -Wno-maybe-uninitialized)
if(IPSPH_WARNINGS_AS_ERRORS)
  target_compile_options(ipsph_core PRIVATE -Werror)
endif()

add_executable(ipsph app/main.cpp)
target_link_libraries(ipsph PRIVATE ipsph_core CLI11::CLI11)
if(IPSPH_WARNINGS_AS_ERRORS)
  target_compile_options(ipsph PRIVATE -Werror)
endif()

if(IPSPH_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  file(GLOB IPSPH_TEST_SOURCES CONFIGURE_DEPENDS tests/*.cpp)
  add_executable(ipsph_tests ${IPSPH_TEST_SOURCES})
  target_link_libraries(ipsph_tests PRIVATE ipsph_core GTest::gtest GTest::gtest_main)
  target_compile_definitions(ipsph_tests PRIVATE IPSPH_BINARY="$<TARGET_FILE:ipsph>")
  add_dependencies(ipsph_tests ipsph)
  if(IPSPH_WARNINGS_AS_ERRORS)
    target_compile_options(ipsph_tests PRIVATE -Werror)
  endif()
  include(GoogleTest)
  gtest_discover_tests(ipsph_tests WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}
                       PROPERTIES ENVIRONMENT "OMP_NUM_THREADS=2" DISCOVERY_TIMEOUT 60)
endif()

if(IPSPH_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  file(GLOB IPSPH_BENCH_SOURCES CONFIGURE_DEPENDS bench/*.cpp)
  if(IPSPH_BENCH_SOURCES)
    add_executable(ipsph_bench ${IPSPH_BENCH_SOURCES})
    target_link_libraries(ipsph_bench PRIVATE ipsph_core benchmark::benchmark benchmark::benchmark_main)
  endif()
endif()
