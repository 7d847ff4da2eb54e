# Run at every build (not only at configure): writes OUT with the engine version
# 0.1.0+<git sha>[-dirty], rewriting it only when the version changed, so a build tree
# configured long ago still records the commit its engine was built from.
execute_process(COMMAND git rev-parse --short=12 HEAD WORKING_DIRECTORY ${SOURCE_DIR}
                OUTPUT_VARIABLE sha OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET
                RESULT_VARIABLE sha_rc)
if(NOT sha_rc EQUAL 0 OR NOT sha)
  set(sha "nogit")
else()
  # tracked files changed since that commit: the engine is not the commit's engine
  execute_process(COMMAND git diff --quiet HEAD -- WORKING_DIRECTORY ${SOURCE_DIR}
                  RESULT_VARIABLE dirty ERROR_QUIET)
  if(NOT dirty EQUAL 0)
    set(sha "${sha}-dirty")
  endif()
endif()
set(text "#define REGIMEMAP_VERSION \"${PROJECT_VERSION}+${sha}\"\n")
if(EXISTS ${OUT})
  file(READ ${OUT} old)
endif()
if(NOT "${old}" STREQUAL "${text}")
  file(WRITE ${OUT} "${text}")
endif()
