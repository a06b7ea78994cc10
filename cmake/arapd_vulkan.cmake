# Vulkan (Debian: libvulkan-dev, with the vk::raii C++ bindings) and glslangValidator (Debian:
# glslang-tools) for the Vulkan compute backend of arapd_gpu. ARAPD_WITH_VULKAN is ON by default
# and switches itself OFF, saying why, when either is missing; arapd_gpu then has only the cpu
# backend and make_backend(BackendKind::kVulkan) reports that the build has no Vulkan.
option(ARAPD_WITH_VULKAN "Build the Vulkan compute backend of arapd_gpu" ON)

if(ARAPD_WITH_VULKAN)
  find_package(Vulkan QUIET)
  find_program(ARAPD_GLSLANG_VALIDATOR glslangValidator
               HINTS "${Vulkan_GLSLANG_VALIDATOR_EXECUTABLE}")
  set(_arapd_vulkan_missing "")
  if(NOT Vulkan_FOUND)
    list(APPEND _arapd_vulkan_missing "the Vulkan loader and headers (libvulkan-dev)")
  elseif(NOT EXISTS "${Vulkan_INCLUDE_DIRS}/vulkan/vulkan_raii.hpp")
    list(APPEND _arapd_vulkan_missing "vulkan/vulkan_raii.hpp (Vulkan-Hpp RAII bindings)")
  endif()
  if(NOT ARAPD_GLSLANG_VALIDATOR)
    list(APPEND _arapd_vulkan_missing "glslangValidator (glslang-tools)")
  endif()
  if(_arapd_vulkan_missing)
    list(JOIN _arapd_vulkan_missing ", " _arapd_vulkan_missing)
    message(STATUS "arapd: Vulkan backend OFF, not found: ${_arapd_vulkan_missing}")
    set(ARAPD_WITH_VULKAN OFF CACHE BOOL "Build the Vulkan compute backend of arapd_gpu" FORCE)
  else()
    message(STATUS "arapd: Vulkan backend ON (${Vulkan_LIBRARIES}, ${ARAPD_GLSLANG_VALIDATOR})")
  endif()
  unset(_arapd_vulkan_missing)
endif()
