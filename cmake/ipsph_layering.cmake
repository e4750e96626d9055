# The module layering of docs/design.md §7, checked by scanning #include "module/..." lines.
# Each module lists the modules its files may include (itself always). tests/, bench/ and
# anything else outside these folders are not checked.
set(IPSPH_LAYERS
  "common:"
  "sph:"
  "energy:sph common"
  "optim:common"
  "scenes:sph"
  "solvers:energy optim scenes sph common"
  "app:solvers scenes energy optim sph common")

# ipsph_check_layering(ROOT OUT): OUT receives one line per forbidden include under ROOT.
function(ipsph_check_layering root out)
  set(modules)
  foreach(layer ${IPSPH_LAYERS})
    string(REGEX REPLACE ":.*" "" module "${layer}")
    list(APPEND modules ${module})
  endforeach()
  set(errors "")
  foreach(layer ${IPSPH_LAYERS})
    string(REGEX REPLACE ":.*" "" module "${layer}")
    string(REGEX REPLACE "^[^:]*:" "" allowed "${layer}")
    separate_arguments(allowed)
    list(APPEND allowed ${module})
    file(GLOB_RECURSE files RELATIVE ${root} ${root}/${module}/*.hpp ${root}/${module}/*.cpp)
    foreach(file ${files})
      file(STRINGS ${root}/${file} includes REGEX "^[ \t]*#[ \t]*include[ \t]*\"[a-z_]+/")
      foreach(line ${includes})
        string(REGEX REPLACE "^[^\"]*\"([a-z_]+)/.*" "\\1" target "${line}")
        list(FIND modules ${target} is_module)
        list(FIND allowed ${target} is_allowed)
        if(is_module GREATER -1 AND is_allowed EQUAL -1)
          string(REGEX REPLACE "^[^\"]*(\"[^\"]*\").*" "\\1" header "${line}")
          string(APPEND errors "  ${file} includes ${header}: ${module}/ may include only ${allowed}\n")
        endif()
      endforeach()
    endforeach()
  endforeach()
  set(${out} "${errors}" PARENT_SCOPE)
endfunction()
