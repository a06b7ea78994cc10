# A run folder as a run killed while writing log.jsonl leaves it (no checkpoints; they are not
# read by arapd-report):  cmake -DFROM=<run> -DTO=<copy> -P report_truncate_log.cmake
file(REMOVE_RECURSE "${TO}")
file(MAKE_DIRECTORY "${TO}")
foreach(name config.toml run.json log.jsonl)
  file(COPY "${FROM}/${name}" DESTINATION "${TO}")
endforeach()
file(APPEND "${TO}/log.jsonl" "{\"stage\": \"I\", \"phase\": \"autoen")
