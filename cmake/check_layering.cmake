# cmake -DROOT=<tree> -P check_layering.cmake: fails (and lists them) on forbidden includes.
include(${CMAKE_CURRENT_LIST_DIR}/ipsph_layering.cmake)
ipsph_check_layering(${ROOT} errors)
if(errors)
  message(FATAL_ERROR "Forbidden includes (docs/design.md §7):\n${errors}")
endif()
message(STATUS "layering: no forbidden include under ${ROOT}")
