# The wheel's native part, built by scikit-build-core (pyproject.toml): glove-sim, the
# firmware built for the host, installed inside the package as ergoglove/_bin/glove-sim
# so that `ergoglove sim-glove`, `demo` and `experiment` work after a plain pip install.
cmake_minimum_required(VERSION 3.20)
project(ergoglove_wheel C)

set(EG_TESTS OFF CACHE BOOL "" FORCE)
add_subdirectory(${CMAKE_CURRENT_SOURCE_DIR}/../firmware firmware)
install(TARGETS glove-sim RUNTIME DESTINATION ergoglove/_bin)
