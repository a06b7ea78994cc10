# LibTorch for learn/ (Debian: libtorch-dev, LibTorch 1.13, CPU). On a GPU machine pass
# -DCMAKE_PREFIX_PATH=$(python3 -c 'import torch;print(torch.utils.cmake_prefix_path)') to build
# against the CUDA LibTorch inside the PyTorch package there (DESIGN.md section 8).
find_package(Torch REQUIRED CONFIG)
# TorchConfig exports the ABI define only as a variable; the imported target must carry it so
# every consumer agrees with the library's std::string layout.
if(TORCH_CXX_FLAGS)
  separate_arguments(ARAPD_TORCH_FLAGS UNIX_COMMAND "${TORCH_CXX_FLAGS}")
  set_property(TARGET torch APPEND PROPERTY INTERFACE_COMPILE_OPTIONS ${ARAPD_TORCH_FLAGS})
endif()
