# Warnings on, everywhere we compile our own code.
set(AMLOC_WARNING_FLAGS -Wall -Wextra -Wno-unknown-pragmas)

if(AMLOC_NATIVE)
  add_compile_options(-march=native)
endif()

if(AMLOC_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer
                      -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

# amloc_target_warnings(target): apply the project's warning flags.
function(amloc_target_warnings target)
  target_compile_options(${target} PRIVATE ${AMLOC_WARNING_FLAGS})
endfunction()
