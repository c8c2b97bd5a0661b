# systemd-analyze verify on pinarrayd.service: copy the unit, point ExecStart at the built binary
# (verify checks that the executable exists), fail on any diagnostic about the unit.
file(READ ${UNIT} text)
string(REGEX REPLACE "ExecStart=[^ \n]+" "ExecStart=${BIN}" text "${text}")
file(MAKE_DIRECTORY ${OUT})
file(WRITE ${OUT}/pinarrayd.service "${text}")
execute_process(COMMAND ${ANALYZE} verify --man=no ${OUT}/pinarrayd.service
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
message("${out}${err}")
# Diagnostics about other units on this host (no systemd as PID 1 in a container) are not ours.
string(REGEX MATCHALL "[^\n]*pinarrayd\\.service[^\n]*" ours "${err}${out}")
if(NOT rc EQUAL 0 OR ours)
  message(FATAL_ERROR "systemd-analyze verify failed (rc ${rc}): ${ours}")
endif()
