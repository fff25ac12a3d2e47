# The extension hitscan._core: thin nanobind bindings over the static library.
if(NOT SKBUILD)
  message(WARNING "Building the Python extension outside pip. The usual way is:\n"
                  "  pip install .            (or, for development,)\n"
                  "  pip install --no-build-isolation -Ceditable.rebuild=true -ve .")
endif()

find_package(Python 3.9 REQUIRED COMPONENTS Interpreter Development.Module
             OPTIONAL_COMPONENTS Development.SABIModule)
execute_process(COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
                OUTPUT_STRIP_TRAILING_WHITESPACE OUTPUT_VARIABLE nanobind_ROOT)
find_package(nanobind CONFIG REQUIRED)

nanobind_add_module(_core STABLE_ABI NB_STATIC
  bindings/module.cpp
  bindings/bind_errors.cpp
  bindings/bind_mesh.cpp
  bindings/bind_accel.cpp
  bindings/bind_instances.cpp
  bindings/python_call.cpp)
target_link_libraries(_core PRIVATE hitscan::hitscan)
install(TARGETS _core LIBRARY DESTINATION hitscan)

# Typed signatures for editors: hitscan/_core.pyi, generated from the built module.
nanobind_add_stub(_core_stub MODULE _core OUTPUT _core.pyi
                  PYTHON_PATH $<TARGET_FILE_DIR:_core> DEPENDS _core MARKER_FILE py.typed)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/_core.pyi ${CMAKE_CURRENT_BINARY_DIR}/py.typed
        DESTINATION hitscan)
