# A project of its own that uses the installed gaintune package:
#   cmake -S examples/consumer -B build-consumer -DCMAKE_PREFIX_PATH=<gaintune's install prefix>
cmake_minimum_required(VERSION 3.22)
project(gaintune_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
find_package(gaintune CONFIG REQUIRED)
add_executable(tune_tracking main.cc)
target_compile_options(tune_tracking PRIVATE -Wall -Wextra)
target_link_libraries(tune_tracking PRIVATE gaintune::gaintune)
