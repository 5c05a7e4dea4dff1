# libFuzzer builds of the problem loader (+ the designs of a loaded problem) and of the closed-form
# designs and CSV reader on raw bytes (design_fuzz); .ci/fuzz.sh runs both. A project of its own, so that the
# library is compiled with the fuzzer's instrumentation and clang-14, apart from the normal build:
#   CC=clang-14 CXX=clang++-14 cmake -S fuzz -B build-fuzz && cmake --build build-fuzz -j2
# Debian packages: clang-14 libclang-rt-14-dev (libFuzzer's runtime; libfuzzer-14-dev not needed).
cmake_minimum_required(VERSION 3.22)
project(gaintune_fuzz LANGUAGES C CXX)
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "the fuzz build needs clang: CC=clang-14 CXX=clang++-14 (apt-get install -y clang-14 libclang-rt-14-dev)")
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Fuzz CACHE STRING "Build type" FORCE)
endif()
get_filename_component(GAINTUNE_ROOT ${CMAKE_CURRENT_SOURCE_DIR}/.. ABSOLUTE)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(NLopt REQUIRED)
find_package(SUNDIALS REQUIRED COMPONENTS cvodes nvecserial sunlinsoldense sunmatrixdense)
find_package(nlohmann_json 3.11 REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(IPOPT REQUIRED IMPORTED_TARGET ipopt)

# Usual fuzzing flags: light optimisation, line tables for the stack traces.
set(CMAKE_CXX_FLAGS_FUZZ "-O1 -gline-tables-only")
set(CMAKE_C_FLAGS_FUZZ "-O1 -gline-tables-only")
set(SANITIZE -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
set(GAINTUNE_GIT_COMMIT "fuzz")
configure_file(${GAINTUNE_ROOT}/src/core/version.cc.in ${CMAKE_BINARY_DIR}/generated/version.cc @ONLY)
# What ParseProblem and ComputeDesign reach, not the whole library: the sanitized clang build of every file takes
# ~20 min on 2 cores. A link error naming a gaintune symbol means the loader now calls into another
# folder: add it here.
file(GLOB LIB_SOURCES CONFIGURE_DEPENDS
     ${GAINTUNE_ROOT}/src/io/problem_file.cc ${GAINTUNE_ROOT}/src/io/json_reader.cc
     ${GAINTUNE_ROOT}/src/io/sha256.cc ${GAINTUNE_ROOT}/src/core/problem.cc
     ${GAINTUNE_ROOT}/src/plant/*.cc ${GAINTUNE_ROOT}/src/road/*.cc ${GAINTUNE_ROOT}/src/sim/*.cc
     ${GAINTUNE_ROOT}/src/core/designs.cc ${GAINTUNE_ROOT}/src/core/vocabulary.cc
     ${GAINTUNE_ROOT}/src/design/*.cc)
add_library(gaintune_fuzzlib STATIC ${LIB_SOURCES} ${CMAKE_BINARY_DIR}/generated/version.cc)
target_include_directories(gaintune_fuzzlib PUBLIC ${GAINTUNE_ROOT}/include PRIVATE ${GAINTUNE_ROOT}/src)
target_compile_options(gaintune_fuzzlib PRIVATE -fsanitize=fuzzer-no-link ${SANITIZE})
target_link_libraries(gaintune_fuzzlib
  PUBLIC Eigen3::Eigen NLopt::nlopt SUNDIALS::cvodes SUNDIALS::nvecserial SUNDIALS::sunlinsoldense
         SUNDIALS::sunmatrixdense nlohmann_json::nlohmann_json PkgConfig::IPOPT)

add_executable(problem_loader_fuzz problem_loader_fuzz.cc)
target_compile_options(problem_loader_fuzz PRIVATE -fsanitize=fuzzer ${SANITIZE})
target_link_options(problem_loader_fuzz PRIVATE -fsanitize=fuzzer ${SANITIZE})
target_link_libraries(problem_loader_fuzz PRIVATE gaintune_fuzzlib)

add_executable(design_fuzz design_fuzz.cc)
target_compile_options(design_fuzz PRIVATE -fsanitize=fuzzer ${SANITIZE})
target_link_options(design_fuzz PRIVATE -fsanitize=fuzzer ${SANITIZE})
target_link_libraries(design_fuzz PRIVATE gaintune_fuzzlib)
