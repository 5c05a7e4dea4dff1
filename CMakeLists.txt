cmake_minimum_required(VERSION 3.22)
project(gaintune VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(GAINTUNE_BUILD_TESTS "Build the GoogleTest suite" ON)
option(GAINTUNE_BUILD_BENCH "Build the Google Benchmark micro-benchmarks" ON)
option(GAINTUNE_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(GAINTUNE_TSAN "Build with ThreadSanitizer (.ci/tsan.sh: the service tests)" OFF)
option(GAINTUNE_BUILD_FUZZ "Build the libFuzzer targets of fuzz/ (clang, with GAINTUNE_SANITIZE)" OFF)
# Which test executables: all (gaintune_tests + gaintune_service_tests + consumer_project) or
# service (gaintune_service_tests only: the ThreadSanitizer build).
set(GAINTUNE_TEST_SET "all" CACHE STRING "all | service")
set_property(CACHE GAINTUNE_TEST_SET PROPERTY STRINGS all service)

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
endif()

# Sanitizer builds: the flags every object is compiled with, and the link options that every
# binary (and the installed package's consumers) needs.
set(GAINTUNE_SANITIZER_COMPILE "")
set(GAINTUNE_SANITIZER_LINK "")
if(GAINTUNE_SANITIZE AND GAINTUNE_TSAN)
  message(FATAL_ERROR "GAINTUNE_SANITIZE (ASan+UBSan) and GAINTUNE_TSAN cannot be combined")
endif()
if(GAINTUNE_SANITIZE)
  set(GAINTUNE_SANITIZER_COMPILE -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  set(GAINTUNE_SANITIZER_LINK -fsanitize=address,undefined)
elseif(GAINTUNE_TSAN)
  set(GAINTUNE_SANITIZER_COMPILE -fsanitize=thread -fno-omit-frame-pointer)
  set(GAINTUNE_SANITIZER_LINK -fsanitize=thread)
endif()
if(GAINTUNE_BUILD_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang" OR NOT GAINTUNE_SANITIZE)
    message(FATAL_ERROR "GAINTUNE_BUILD_FUZZ needs clang and GAINTUNE_SANITIZE=ON: "
                        "CC=clang-14 CXX=clang++-14 cmake -DGAINTUNE_SANITIZE=ON -DGAINTUNE_BUILD_FUZZ=ON "
                        "(apt-get install -y clang-14 libclang-rt-14-dev)")
  endif()
  # Coverage instrumentation for libFuzzer in every object; only the fuzz targets link its main.
  list(APPEND GAINTUNE_SANITIZER_COMPILE -fsanitize=fuzzer-no-link)
endif()
add_compile_options(${GAINTUNE_SANITIZER_COMPILE})
add_link_options(${GAINTUNE_SANITIZER_LINK})

# Every dependency is a Debian 12 package; a missing one stops here naming the package.
macro(gaintune_require pkg debian)
  find_package(${pkg} ${ARGN} QUIET)
  if(NOT ${pkg}_FOUND)
    message(FATAL_ERROR "gaintune needs ${pkg}: apt-get install -y ${debian}")
  endif()
endmacro()
gaintune_require(Eigen3 libeigen3-dev 3.4 NO_MODULE)
gaintune_require(NLopt libnlopt-cxx-dev)
gaintune_require(SUNDIALS libsundials-dev COMPONENTS cvodes nvecserial sunlinsoldense sunmatrixdense)
gaintune_require(nlohmann_json nlohmann-json3-dev 3.11)
gaintune_require(CLI11 libcli11-dev)
gaintune_require(Boost libboost-dev 1.74)
gaintune_require(SQLite3 libsqlite3-dev)
gaintune_require(Pagmo libpagmo-dev)
find_package(Threads REQUIRED)
find_package(PkgConfig QUIET)
if(NOT PkgConfig_FOUND)
  message(FATAL_ERROR "gaintune needs pkg-config: apt-get install -y pkg-config")
endif()
pkg_check_modules(IPOPT QUIET IMPORTED_TARGET ipopt)
if(NOT IPOPT_FOUND)
  message(FATAL_ERROR "gaintune needs Ipopt: apt-get install -y coinor-libipopt-dev")
endif()

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

# The commit recorded in results' provenance is read at build time, not at configure time
# (a configured tree rebuilt after a commit names the new commit).
find_package(Git QUIET)
add_custom_target(gaintune_version
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DIN=${PROJECT_SOURCE_DIR}/src/core/version.cc.in
          -DOUT=${PROJECT_BINARY_DIR}/generated/version.cc -DPROJECT_VERSION=${PROJECT_VERSION}
          "-DGIT_EXECUTABLE=${GIT_EXECUTABLE}" -P ${PROJECT_SOURCE_DIR}/cmake/git_commit.cmake
  BYPRODUCTS ${PROJECT_BINARY_DIR}/generated/version.cc
  COMMENT "Reading the git commit"
  VERBATIM)

# The library: every .cc under src/ except the CLI.
file(GLOB_RECURSE GAINTUNE_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/src/*.cc)
list(FILTER GAINTUNE_SOURCES EXCLUDE REGEX ".*/src/cli/.*")
# The service (src/service, src/store): ON by default; OFF builds the library, CLI and tests
# without it (a faster build while working on the rest).
option(GAINTUNE_BUILD_SERVICE "Build the HTTP service and its store" ON)
if(NOT GAINTUNE_BUILD_SERVICE)
  list(FILTER GAINTUNE_SOURCES EXCLUDE REGEX ".*/src/(service|store|worker)/.*")
endif()
add_library(gaintune ${GAINTUNE_SOURCES} ${PROJECT_BINARY_DIR}/generated/version.cc)
add_library(gaintune::gaintune ALIAS gaintune)
add_dependencies(gaintune gaintune_version)
if(GAINTUNE_SANITIZER_LINK)
  # A sanitized static library needs the sanitizer runtimes wherever it is linked (the installed
  # package's consumers too).
  target_link_options(gaintune INTERFACE ${GAINTUNE_SANITIZER_LINK})
endif()
target_include_directories(gaintune
  PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
  PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_compile_options(gaintune PRIVATE -Wall -Wextra)
target_link_libraries(gaintune
  PUBLIC Eigen3::Eigen Threads::Threads
  PRIVATE NLopt::nlopt SUNDIALS::cvodes SUNDIALS::nvecserial SUNDIALS::sunlinsoldense
          SUNDIALS::sunmatrixdense nlohmann_json::nlohmann_json PkgConfig::IPOPT Boost::headers SQLite::SQLite3
          Pagmo::pagmo)

file(GLOB GAINTUNE_CLI_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/src/cli/*.cc)
if(NOT GAINTUNE_BUILD_SERVICE)
  list(FILTER GAINTUNE_CLI_SOURCES EXCLUDE REGEX ".*/src/cli/(serve|submit|worker)_command\\.cc")
endif()
add_executable(gaintune_cli ${GAINTUNE_CLI_SOURCES})
set_target_properties(gaintune_cli PROPERTIES OUTPUT_NAME gaintune RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
target_include_directories(gaintune_cli PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_compile_options(gaintune_cli PRIVATE -Wall -Wextra)
target_link_libraries(gaintune_cli PRIVATE gaintune CLI11::CLI11 nlohmann_json::nlohmann_json)
if(NOT GAINTUNE_BUILD_SERVICE)
  target_compile_definitions(gaintune_cli PRIVATE GAINTUNE_NO_SERVICE)
endif()

if(GAINTUNE_BUILD_TESTS)
  enable_testing()
  find_package(GTest QUIET)
  if(NOT GTest_FOUND)
    message(FATAL_ERROR "gaintune tests need GoogleTest: apt-get install -y libgtest-dev libgmock-dev")
  endif()
  include(GoogleTest)
  # One test executable per suite: the service's tests (real server processes over loopback) are
  # their own, so that the ThreadSanitizer build compiles only them.
  file(GLOB_RECURSE GAINTUNE_TEST_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/tests/*_test.cc)
  file(GLOB GAINTUNE_SERVICE_TEST_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/tests/service/*_test.cc)
  list(FILTER GAINTUNE_TEST_SOURCES EXCLUDE REGEX ".*/tests/service/.*")
  set(GAINTUNE_TEST_TARGETS "")
  if(GAINTUNE_TEST_SET STREQUAL "all")
    add_executable(gaintune_tests ${GAINTUNE_TEST_SOURCES})
    list(APPEND GAINTUNE_TEST_TARGETS gaintune_tests)
  elseif(NOT GAINTUNE_TEST_SET STREQUAL "service")
    message(FATAL_ERROR "GAINTUNE_TEST_SET is '${GAINTUNE_TEST_SET}': it must be all or service")
  endif()
  if(GAINTUNE_BUILD_SERVICE)
    add_executable(gaintune_service_tests ${GAINTUNE_SERVICE_TEST_SOURCES})
    list(APPEND GAINTUNE_TEST_TARGETS gaintune_service_tests)
  endif()
  foreach(t IN LISTS GAINTUNE_TEST_TARGETS)
    target_include_directories(${t} PRIVATE ${PROJECT_SOURCE_DIR}/src ${PROJECT_SOURCE_DIR}/tests)
    # The tests' own code at -O1 in a release build: half the compile time of -O3 (Eigen's
    # templates instantiated in a test file, e.g. a reference eigenvalue solver, cost minutes at
    # -O3), while the library they test stays at the build's -O3.
    target_compile_options(${t} PRIVATE -Wall -Wextra $<$<CONFIG:Release>:-O1>)
    target_compile_definitions(${t} PRIVATE
      GAINTUNE_SOURCE_DIR="${PROJECT_SOURCE_DIR}" GAINTUNE_CLI="$<TARGET_FILE:gaintune_cli>")
    target_link_libraries(${t} PRIVATE gaintune GTest::gtest GTest::gtest_main GTest::gmock
                          nlohmann_json::nlohmann_json)
    gtest_discover_tests(${t} WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} DISCOVERY_TIMEOUT 60)
  endforeach()
  if(GAINTUNE_TEST_SET STREQUAL "all")
    # The installed package used by a project of its own (examples/consumer): install into a
    # scratch prefix, configure, build and run the consumer against it.
    string(REPLACE ";" " " GAINTUNE_CONSUMER_FLAGS "${GAINTUNE_SANITIZER_COMPILE}")
    string(REPLACE "-fsanitize=fuzzer-no-link" "" GAINTUNE_CONSUMER_FLAGS "${GAINTUNE_CONSUMER_FLAGS}")
    add_test(NAME consumer_project
             COMMAND bash ${PROJECT_SOURCE_DIR}/examples/consumer/run_test.sh ${PROJECT_BINARY_DIR}
                     ${PROJECT_SOURCE_DIR} ${CMAKE_COMMAND} ${CMAKE_CXX_COMPILER} "${GAINTUNE_CONSUMER_FLAGS}")
    set_tests_properties(consumer_project PROPERTIES TIMEOUT 600 RUN_SERIAL TRUE)
  endif()
  # The firmware export sweep (issue 17, tests/export/firmware_sweep.py): every export of the
  # committed results compiled -std=c99 -pedantic -Werror for the host (gcc, clang-14) and its
  # harness run; with gcc-arm-none-eabi, gcc-arm-linux-gnueabihf and qemu-user (.ci/packages) also
  # the Cortex-M4F/M0 compiles and the harness under qemu-arm (otherwise a 'skipped' line). Two
  # workers; not in the sanitizer builds (it tests the generated C, not the library).
  find_program(GAINTUNE_SWEEP_PYTHON NAMES python3)
  if(GAINTUNE_SWEEP_PYTHON AND GAINTUNE_TEST_SET STREQUAL "all" AND NOT GAINTUNE_SANITIZE AND NOT GAINTUNE_TSAN)
    add_test(NAME export_firmware_sweep
             COMMAND ${GAINTUNE_SWEEP_PYTHON} ${PROJECT_SOURCE_DIR}/tests/export/firmware_sweep.py
                     $<TARGET_FILE:gaintune_cli> ${PROJECT_SOURCE_DIR} --jobs 2)
    set_tests_properties(export_firmware_sweep PROPERTIES TIMEOUT 600 PROCESSORS 2)
  endif()
endif()

# The package: cmake --install puts the library, its public headers and the CLI under the
# prefix; find_package(gaintune CONFIG REQUIRED) then gives gaintune::gaintune.
install(TARGETS gaintune EXPORT gaintuneTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(TARGETS gaintune_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY ${PROJECT_SOURCE_DIR}/include/gaintune DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(EXPORT gaintuneTargets NAMESPACE gaintune:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/gaintune)
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/gaintuneConfig.cmake.in
                              ${PROJECT_BINARY_DIR}/gaintuneConfig.cmake
                              INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/gaintune)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/gaintuneConfigVersion.cmake
                                 VERSION ${PROJECT_VERSION} COMPATIBILITY SameMajorVersion)
install(FILES ${PROJECT_BINARY_DIR}/gaintuneConfig.cmake ${PROJECT_BINARY_DIR}/gaintuneConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/gaintune)

if(GAINTUNE_BUILD_BENCH AND EXISTS ${PROJECT_SOURCE_DIR}/bench/CMakeLists.txt)
  add_subdirectory(bench)
endif()
if(GAINTUNE_BUILD_FUZZ)
  add_subdirectory(fuzz)
endif()

# ---- gaintune serve (issue 12): the web page, Chart.js and the shipped problems embedded in
# the library at build time (src/service/web/embed.cmake writes generated/web_assets.cc). -------
if(GAINTUNE_BUILD_SERVICE)  # (the option above; OFF leaves the service out)
set(GAINTUNE_WEB_DIR ${PROJECT_SOURCE_DIR}/src/service/web)
set(GAINTUNE_CHARTJS /usr/share/javascript/chart.js/chart.min.js)
if(NOT EXISTS ${GAINTUNE_CHARTJS})
  message(FATAL_ERROR "gaintune serve's page needs Chart.js: apt-get install -y libjs-chart.js")
endif()
set(GAINTUNE_WEB_ASSET_PAIRS
    "/|${GAINTUNE_WEB_DIR}/index.html" "/app.js|${GAINTUNE_WEB_DIR}/app.js" "/style.css|${GAINTUNE_WEB_DIR}/style.css"
    "/chart.js|${GAINTUNE_CHARTJS}" "/problems/kubota-m110x.json|${PROJECT_SOURCE_DIR}/problems/kubota-m110x.json"
    "/problems/ctms-bus.json|${PROJECT_SOURCE_DIR}/problems/ctms-bus.json")
set(GAINTUNE_WEB_ASSET_FILES "")
foreach(pair IN LISTS GAINTUNE_WEB_ASSET_PAIRS)
  string(REGEX REPLACE "^[^|]*\\|" "" file "${pair}")
  list(APPEND GAINTUNE_WEB_ASSET_FILES ${file})
endforeach()
string(REPLACE ";" "," GAINTUNE_WEB_ASSETS_ARG "${GAINTUNE_WEB_ASSET_PAIRS}")
set(GAINTUNE_WEB_ASSETS_CC ${PROJECT_BINARY_DIR}/generated/web_assets.cc)
add_custom_command(OUTPUT ${GAINTUNE_WEB_ASSETS_CC}
  COMMAND ${CMAKE_COMMAND} -DOUT=${GAINTUNE_WEB_ASSETS_CC} -DASSETS=${GAINTUNE_WEB_ASSETS_ARG}
          -P ${GAINTUNE_WEB_DIR}/embed.cmake
  DEPENDS ${GAINTUNE_WEB_DIR}/embed.cmake ${GAINTUNE_WEB_ASSET_FILES}
  COMMENT "Embedding the service's web page, Chart.js and the shipped problems" VERBATIM)
target_sources(gaintune PRIVATE ${GAINTUNE_WEB_ASSETS_CC})
endif()
# ---- end of gaintune serve -------------------------------------------------------------------

# ---- browser test of the service page (tests/browser) ----
# Debian's chromium headless drives the page of `gaintune serve` over the DevTools protocol
# (tests/browser/browser_test.py). Skipped (77) without /usr/bin/chromium or the python module
# websocket: apt-get install -y chromium python3-websocket. Screenshots: build/browser/*.png.
# In the release build only: a sanitized server tunes the tractor several times slower.
if(GAINTUNE_BUILD_SERVICE AND GAINTUNE_BUILD_TESTS AND GAINTUNE_TEST_SET STREQUAL "all" AND
   NOT GAINTUNE_SANITIZE AND NOT GAINTUNE_TSAN)
  # Debian's python3 first: python3-websocket is installed for it (not for a pyenv python3).
  find_program(GAINTUNE_BROWSER_TEST_PYTHON NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
  if(NOT GAINTUNE_BROWSER_TEST_PYTHON)
    find_program(GAINTUNE_BROWSER_TEST_PYTHON NAMES python3)
  endif()
  if(GAINTUNE_BROWSER_TEST_PYTHON)
    add_test(NAME browser_page
             COMMAND ${GAINTUNE_BROWSER_TEST_PYTHON} ${PROJECT_SOURCE_DIR}/tests/browser/browser_test.py
                     ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR})
    set_tests_properties(browser_page PROPERTIES TIMEOUT 600 SKIP_RETURN_CODE 77 RUN_SERIAL TRUE)
  else()
    message(STATUS "no python3: the test browser_page is left out")
  endif()
endif()
# ---- end of browser test ----

# ---- PostgreSQL store (issue 13) ----
# src/store/postgres_store.cc (OpenPostgresStore, gaintune/store/postgres.h) on libpq's C API.
# tests/store/store_conformance_test.cc (in gaintune_tests) runs the store contract against SQLite
# and, when GAINTUNE_TEST_POSTGRES_URI names a server, PostgreSQL (skipped without it); a throw-away
# server: eval "$(bash tests/store/pg_cluster.sh start)" ... pg_cluster.sh stop "$GAINTUNE_TEST_POSTGRES_DIR".
if(GAINTUNE_BUILD_SERVICE)
  pkg_check_modules(LIBPQ QUIET IMPORTED_TARGET libpq)
  if(NOT LIBPQ_FOUND)
    message(FATAL_ERROR "gaintune's PostgreSQL job store needs libpq: apt-get install -y libpq-dev")
  endif()
  target_link_libraries(gaintune PRIVATE PkgConfig::LIBPQ)
  if(TARGET gaintune_tests)
    # The conformance test talks to the server itself too (CREATE DATABASE, pg_terminate_backend).
    target_link_libraries(gaintune_tests PRIVATE PkgConfig::LIBPQ)
  endif()
elseif(TARGET gaintune_tests)
  # Without the service there is no store to test.
  get_target_property(GAINTUNE_PG_TEST_SOURCES gaintune_tests SOURCES)
  list(FILTER GAINTUNE_PG_TEST_SOURCES EXCLUDE REGEX ".*/tests/store/.*")
  set_property(TARGET gaintune_tests PROPERTY SOURCES ${GAINTUNE_PG_TEST_SOURCES})
endif()
# ---- end of PostgreSQL store ----
