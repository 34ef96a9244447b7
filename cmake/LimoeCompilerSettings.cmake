# Compiler flags for our own targets, ccache, and the shared torch precompiled header.
find_program(LIMOE_CCACHE ccache)
if(LIMOE_CCACHE AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${LIMOE_CCACHE})
  # PCH + ccache needs these sloppiness settings, or every PCH use is a miss.
  set(ENV{CCACHE_SLOPPINESS} "pch_defines,time_macros,include_file_mtime,include_file_ctime")
endif()

# limoe_warnings(target): strict warnings on our code (torch headers come in as SYSTEM).
function(limoe_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wno-unused-parameter)
  if(LIMOE_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
endfunction()
