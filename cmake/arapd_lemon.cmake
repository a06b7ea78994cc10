# LEMON graph library (Debian: liblemon-dev) for exact optimal transport (network simplex).
# Its package config only sets variables, so wrap them in an imported target.
find_package(lemon REQUIRED CONFIG)
if(NOT TARGET arapd::lemon)
  add_library(arapd::lemon INTERFACE IMPORTED)
  set_target_properties(arapd::lemon PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${LEMON_INCLUDE_DIRS}"
                                                INTERFACE_LINK_LIBRARIES "${LEMON_LIBRARIES}")
endif()
