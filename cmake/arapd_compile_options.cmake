# Per-target warning and language settings, applied with arapd_target_defaults(<target>).
# No global flags and no -march=native: SIMD paths use function multiversioning instead.
function(arapd_target_defaults target)
  target_compile_features(${target} PUBLIC cxx_std_17)
  set_target_properties(${target} PROPERTIES CXX_EXTENSIONS OFF POSITION_INDEPENDENT_CODE ON)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wno-unused-parameter)
endfunction()
