# Runs one arapd-data command and checks what it promises (used by the apps.data_* tests):
#   cmake -DEXE=<arapd-data> [-DEXPECT=0] [-DREGEX=..] [-DFORBID=..] [-DABSENT=path]
#         [-DCOUNT_DIR=dir -DCOUNT=n] [-DCOPY_FROM=dir -DCOPY_TO=dir] [-DDELETE=path]
#         -P run_data_check.cmake -- <arguments of arapd-data>
# EXPECT  exit code the command must return (default 0)
# REGEX   must match its stdout + stderr; FORBID must not
# ABSENT  removed before the run and must not exist after it (no partial output folder)
# COUNT_DIR / COUNT  the folder must hold exactly COUNT files after the run
# COPY_FROM / COPY_TO / DELETE  set up a damaged input before the run: copy a folder, then
#         delete one file of the copy
cmake_minimum_required(VERSION 3.16)

set(args)
set(after_dashes FALSE)
math(EXPR last "${CMAKE_ARGC} - 1")
foreach(i RANGE 0 ${last})
  if(after_dashes)
    list(APPEND args "${CMAKE_ARGV${i}}")
  elseif("${CMAKE_ARGV${i}}" STREQUAL "--")
    set(after_dashes TRUE)
  endif()
endforeach()
if(NOT DEFINED EXPECT)
  set(EXPECT 0)
endif()

if(DEFINED ABSENT)
  file(REMOVE_RECURSE "${ABSENT}")
endif()
if(DEFINED COPY_FROM)
  file(REMOVE_RECURSE "${COPY_TO}")
  file(COPY "${COPY_FROM}/" DESTINATION "${COPY_TO}")
endif()
if(DEFINED DELETE)
  file(REMOVE "${DELETE}")
endif()

execute_process(COMMAND "${EXE}" ${args} RESULT_VARIABLE rc OUTPUT_VARIABLE out
                ERROR_VARIABLE err)
set(all "${out}${err}")
message("${all}")
string(REPLACE ";" " " shown "${args}")

if(NOT "${rc}" STREQUAL "${EXPECT}")
  message(FATAL_ERROR "arapd-data ${shown}: exit code ${rc}, expected ${EXPECT}")
endif()
if(DEFINED REGEX AND NOT all MATCHES "${REGEX}")
  message(FATAL_ERROR "arapd-data ${shown}: output does not match '${REGEX}'")
endif()
if(DEFINED FORBID AND all MATCHES "${FORBID}")
  message(FATAL_ERROR "arapd-data ${shown}: output matches '${FORBID}', which it must not")
endif()
if(DEFINED ABSENT)
  if(EXISTS "${ABSENT}")
    message(FATAL_ERROR "arapd-data ${shown}: '${ABSENT}' exists after the run; expected none")
  endif()
  # Nor may a temporary sibling (".<name>.tmp...") be left behind.
  get_filename_component(parent "${ABSENT}" DIRECTORY)
  get_filename_component(leaf "${ABSENT}" NAME)
  file(GLOB leftovers LIST_DIRECTORIES TRUE "${parent}/.${leaf}.*")
  if(leftovers)
    message(FATAL_ERROR "arapd-data ${shown}: temporary output left behind: ${leftovers}")
  endif()
endif()
if(DEFINED COUNT_DIR)
  file(GLOB files LIST_DIRECTORIES FALSE "${COUNT_DIR}/*")
  list(LENGTH files n)
  if(NOT n EQUAL COUNT)
    message(FATAL_ERROR "arapd-data ${shown}: '${COUNT_DIR}' holds ${n} files, expected ${COUNT}")
  endif()
endif()
