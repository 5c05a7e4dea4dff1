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

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
endif()

if(GAINTUNE_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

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

find_package(Git QUIET)
set(GAINTUNE_GIT_COMMIT "unknown")
if(GIT_FOUND AND EXISTS "${PROJECT_SOURCE_DIR}/.git")
  execute_process(COMMAND ${GIT_EXECUTABLE} rev-parse --short=12 HEAD
                  WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
                  OUTPUT_VARIABLE GAINTUNE_GIT_COMMIT OUTPUT_STRIP_TRAILING_WHITESPACE
                  ERROR_QUIET)
endif()
configure_file(src/core/version.cc.in ${PROJECT_BINARY_DIR}/generated/version.cc @ONLY)

# The library: every .cc under src/ except the CLI.
file(GLOB_RECURSE GAINTUNE_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/src/*.cc)
list(FILTER GAINTUNE_SOURCES EXCLUDE REGEX ".*/src/cli/.*")
# The service (src/service, src/store): ON by default; OFF builds the library, CLI and tests
# without it (a faster build while working on the rest).
option(GAINTUNE_BUILD_SERVICE "Build the HTTP service and its store" ON)
if(NOT GAINTUNE_BUILD_SERVICE)
  list(FILTER GAINTUNE_SOURCES EXCLUDE REGEX ".*/src/(service|store)/.*")
endif()
add_library(gaintune ${GAINTUNE_SOURCES} ${PROJECT_BINARY_DIR}/generated/version.cc)
add_library(gaintune::gaintune ALIAS gaintune)
if(GAINTUNE_SANITIZE)
  # A sanitized static library needs the sanitizer runtimes wherever it is linked (the installed
  # package's consumers too).
  target_link_options(gaintune INTERFACE -fsanitize=address,undefined)
endif()
target_include_directories(gaintune
  PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
  PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_compile_options(gaintune PRIVATE -Wall -Wextra)
target_link_libraries(gaintune
  PUBLIC Eigen3::Eigen Threads::Threads
  PRIVATE NLopt::nlopt SUNDIALS::cvodes SUNDIALS::nvecserial SUNDIALS::sunlinsoldense
          SUNDIALS::sunmatrixdense nlohmann_json::nlohmann_json PkgConfig::IPOPT Boost::headers SQLite::SQLite3)

file(GLOB GAINTUNE_CLI_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/src/cli/*.cc)
if(NOT GAINTUNE_BUILD_SERVICE)
  list(FILTER GAINTUNE_CLI_SOURCES EXCLUDE REGEX ".*/src/cli/(serve|submit)_command\\.cc")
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
  file(GLOB_RECURSE GAINTUNE_TEST_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/tests/*_test.cc)
  if(NOT GAINTUNE_BUILD_SERVICE)
    list(FILTER GAINTUNE_TEST_SOURCES EXCLUDE REGEX ".*/tests/service/.*")
  endif()
  add_executable(gaintune_tests ${GAINTUNE_TEST_SOURCES})
  target_include_directories(gaintune_tests PRIVATE ${PROJECT_SOURCE_DIR}/src ${PROJECT_SOURCE_DIR}/tests)
  target_compile_options(gaintune_tests PRIVATE -Wall -Wextra)
  target_compile_definitions(gaintune_tests PRIVATE
    GAINTUNE_SOURCE_DIR="${PROJECT_SOURCE_DIR}" GAINTUNE_CLI="$<TARGET_FILE:gaintune_cli>")
  target_link_libraries(gaintune_tests PRIVATE gaintune GTest::gtest GTest::gtest_main GTest::gmock
                        nlohmann_json::nlohmann_json)
  include(GoogleTest)
  gtest_discover_tests(gaintune_tests WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} DISCOVERY_TIMEOUT 60)
  # The installed package used by a project of its own (examples/consumer): install into a
  # scratch prefix, configure, build and run the consumer against it.
  add_test(NAME consumer_project
           COMMAND bash ${PROJECT_SOURCE_DIR}/examples/consumer/run_test.sh ${PROJECT_BINARY_DIR}
                   ${PROJECT_SOURCE_DIR} ${CMAKE_COMMAND} ${CMAKE_CXX_COMPILER}
                   "$<$<BOOL:${GAINTUNE_SANITIZE}>:-fsanitize=address,undefined -fno-omit-frame-pointer>")
  set_tests_properties(consumer_project PROPERTIES TIMEOUT 600 RUN_SERIAL TRUE)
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
