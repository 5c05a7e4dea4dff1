# Run at every build (the gaintune_version target): writes version.cc with the commit of the
# source tree being built, "+dirty" when tracked files differ from it, "unknown" without git.
# configure_file leaves the file untouched when nothing changed, so nothing is recompiled.
# Inputs: SOURCE_DIR, IN, OUT, PROJECT_VERSION, GIT_EXECUTABLE (may be empty).
set(GAINTUNE_GIT_COMMIT "unknown")
if(GIT_EXECUTABLE AND EXISTS "${SOURCE_DIR}/.git")
  execute_process(COMMAND ${GIT_EXECUTABLE} rev-parse --short=12 HEAD
                  WORKING_DIRECTORY ${SOURCE_DIR} RESULT_VARIABLE rc
                  OUTPUT_VARIABLE commit OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
  if(rc EQUAL 0 AND commit)
    set(GAINTUNE_GIT_COMMIT "${commit}")
    execute_process(COMMAND ${GIT_EXECUTABLE} diff-index --quiet HEAD --
                    WORKING_DIRECTORY ${SOURCE_DIR} RESULT_VARIABLE dirty ERROR_QUIET)
    if(NOT dirty EQUAL 0)
      set(GAINTUNE_GIT_COMMIT "${commit}+dirty")
    endif()
  endif()
endif()
configure_file(${IN} ${OUT} @ONLY)
