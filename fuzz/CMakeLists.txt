# libFuzzer targets (a subdirectory of the main project, built with -DGAINTUNE_BUILD_FUZZ=ON in the
# clang ASan + UBSan build of .ci/sanitize.sh; .ci/fuzz.sh runs them):
#   problem_loader_fuzz: the problem-file loader and the designs of the problems it accepts;
#   design_fuzz: the closed-form designs (lqr, dlqr, lqrd, place, the stabilisability test) on raw
#   small matrices, and the CSV road reader.
# The library they link is the project's own, compiled with -fsanitize=fuzzer-no-link (coverage
# counters) besides ASan + UBSan; only these two link libFuzzer's main (-fsanitize=fuzzer).
foreach(target problem_loader_fuzz design_fuzz)
  add_executable(${target} ${target}.cc)
  target_include_directories(${target} PRIVATE ${PROJECT_SOURCE_DIR}/src)
  target_compile_options(${target} PRIVATE -fsanitize=fuzzer)
  target_link_options(${target} PRIVATE -fsanitize=fuzzer)
  target_link_libraries(${target} PRIVATE gaintune)
  set_target_properties(${target} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
endforeach()
