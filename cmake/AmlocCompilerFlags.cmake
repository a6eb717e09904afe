# Warnings on, everywhere we compile our own code.
set(AMLOC_WARNING_FLAGS -Wall -Wextra -Wno-unknown-pragmas)

if(AMLOC_NATIVE)
  add_compile_options(-march=native)
endif()

if(AMLOC_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer
                      -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
  # Eigen switches to its own aligned allocator when __SANITIZE_ADDRESS__ is
  # defined, while Debian's Ceres (built without ASan) uses plain malloc: an
  # Eigen matrix allocated inside libceres and freed in our code (e.g. by
  # ceres::GradientChecker's templates) is then a false heap-buffer-overflow.
  # glibc's malloc is 16-byte aligned, which is all Eigen needs here, so keep
  # both sides on malloc.
  add_compile_definitions(EIGEN_MALLOC_ALREADY_ALIGNED=1)
endif()

# amloc_target_warnings(target): apply the project's warning flags.
function(amloc_target_warnings target)
  target_compile_options(${target} PRIVATE ${AMLOC_WARNING_FLAGS})
endfunction()
