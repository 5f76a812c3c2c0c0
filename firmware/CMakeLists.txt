# Host build of the ergoglove firmware: the portable core, the simulated BNO055, the
# glove built for the host (ports/posix) and the cmocka unit tests.
#   EG_SANITIZE=ON  builds everything with AddressSanitizer + UndefinedBehaviorSanitizer.
#   EG_FUZZ=ON      (with clang) also builds the libFuzzer targets in fuzz/.
cmake_minimum_required(VERSION 3.20)
project(ergoglove_firmware C)

set(CMAKE_C_STANDARD 11)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)

option(EG_SANITIZE "Build with -fsanitize=address,undefined" OFF)
option(EG_FUZZ "Build libFuzzer targets (clang only)" OFF)
option(EG_TESTS "Build the cmocka unit tests" ON)

set(EG_WARNINGS -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wno-sign-conversion
    -Wstrict-prototypes -Wmissing-prototypes -Werror)
if(EG_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=all
                      -fno-omit-frame-pointer -g)
  add_link_options(-fsanitize=address,undefined)
endif()

# The portable core: C11, no heap, no board headers.
file(GLOB EG_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/core/*.c)
add_library(eg_core STATIC ${EG_CORE_SOURCES})
target_include_directories(eg_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/core)
target_compile_options(eg_core PRIVATE ${EG_WARNINGS})

# The simulated BNO055 and its motion sources (host only; may use libm and stdio).
file(GLOB EGSIM_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/sim/*.c)
add_library(egsim STATIC ${EGSIM_SOURCES})
target_include_directories(egsim PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/sim)
target_link_libraries(egsim PUBLIC eg_core m)
target_compile_options(egsim PRIVATE ${EG_WARNINGS})

# The glove built for the host.
file(GLOB EG_POSIX_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/ports/posix/*.c)
if(EG_POSIX_SOURCES)
  add_executable(glove-sim ${EG_POSIX_SOURCES})
  target_link_libraries(glove-sim PRIVATE egsim eg_core m util)
  target_compile_options(glove-sim PRIVATE ${EG_WARNINGS})
  target_compile_definitions(glove-sim PRIVATE _GNU_SOURCE)
endif()

# glove-sim-esp32: firmware/ports/esp32/main.cpp unchanged, against the host implementation
# of the Arduino-ESP32 2.0.14 API it uses (ports/esp32/host), backed by the BNO055 model.
option(EG_ESP32_HOST "Build glove-sim-esp32 (needs a C++ compiler)" ON)
if(EG_ESP32_HOST)
  enable_language(CXX)
  add_executable(glove-sim-esp32 ${CMAKE_CURRENT_SOURCE_DIR}/ports/esp32/main.cpp
                 ${CMAKE_CURRENT_SOURCE_DIR}/ports/esp32/host/arduino_host.cpp)
  target_include_directories(glove-sim-esp32 PRIVATE
                             ${CMAKE_CURRENT_SOURCE_DIR}/ports/esp32/host/include
                             ${CMAKE_CURRENT_SOURCE_DIR}/ports/esp32)
  target_link_libraries(glove-sim-esp32 PRIVATE egsim eg_core m util)
  set_target_properties(glove-sim-esp32 PROPERTIES CXX_STANDARD 17 CXX_STANDARD_REQUIRED ON)
  # CAN node 1 as on the board: every TWAI line of main.cpp runs.
  target_compile_definitions(glove-sim-esp32 PRIVATE EG_ESP32_CAN_NODE=1 _GNU_SOURCE)
  target_compile_options(glove-sim-esp32 PRIVATE -Wall -Wextra -Werror)
  # The test bench's --rate/--seq0/--truth act on what main.cpp passes to eg_glove_init
  # (arduino_host.cpp, __wrap_eg_glove_init): main.cpp itself stays as on the board.
  target_link_options(glove-sim-esp32 PRIVATE -Wl,--wrap=eg_glove_init)
endif()

# Start-up and reset times of the driver against the model over its timing ranges
# (virtual clock): `make bno055-timing` writes them into docs/bno055-model.md.
add_executable(bno055-timing ${CMAKE_CURRENT_SOURCE_DIR}/tools/bno055_timing.c)
target_link_libraries(bno055-timing PRIVATE egsim eg_core m)
target_compile_options(bno055-timing PRIVATE ${EG_WARNINGS})

# Test vectors from protocol/vectors/*.json turned into C arrays by a small script, so
# that the C tests and the Python tests read the very same files.
set(EG_VECTORS_DIR ${CMAKE_CURRENT_SOURCE_DIR}/../protocol/vectors)
file(GLOB EG_VECTOR_FILES CONFIGURE_DEPENDS ${EG_VECTORS_DIR}/*.json)
set(EG_VECTORS_INC ${CMAKE_CURRENT_BINARY_DIR}/generated/eg_vectors.inc)
find_package(Python3 REQUIRED COMPONENTS Interpreter)
add_custom_command(
  OUTPUT ${EG_VECTORS_INC}
  COMMAND Python3::Interpreter ${CMAKE_CURRENT_SOURCE_DIR}/../protocol/tools/vectors_to_c.py
          ${EG_VECTORS_DIR} ${EG_VECTORS_INC}
  DEPENDS ${EG_VECTOR_FILES} ${CMAKE_CURRENT_SOURCE_DIR}/../protocol/tools/vectors_to_c.py
  COMMENT "Generating C test vectors from protocol/vectors")
add_custom_target(eg_vectors DEPENDS ${EG_VECTORS_INC})

if(EG_TESTS)
  enable_testing()
  find_path(CMOCKA_INCLUDE_DIR cmocka.h REQUIRED)
  find_library(CMOCKA_LIBRARY cmocka REQUIRED)
  # Every tests/test_*.c is one test executable and one ctest test.
  file(GLOB EG_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/tests/test_*.c)
  foreach(src ${EG_TEST_SOURCES})
    get_filename_component(name ${src} NAME_WE)
    add_executable(${name} ${src})
    add_dependencies(${name} eg_vectors)
    target_include_directories(${name} PRIVATE ${CMOCKA_INCLUDE_DIR}
                               ${CMAKE_CURRENT_BINARY_DIR}/generated
                               ${CMAKE_CURRENT_SOURCE_DIR}/tests)
    target_link_libraries(${name} PRIVATE egsim eg_core ${CMOCKA_LIBRARY} m)
    target_compile_options(${name} PRIVATE -Wall -Wextra -Werror -Wno-unused-parameter)
    add_test(NAME ${name} COMMAND ${name})
    set_tests_properties(${name} PROPERTIES TIMEOUT 120)
  endforeach()
endif()

if(EG_FUZZ)
  file(GLOB EG_FUZZ_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/fuzz_*.c)
  foreach(src ${EG_FUZZ_SOURCES})
    get_filename_component(name ${src} NAME_WE)
    add_executable(${name} ${src} ${EG_CORE_SOURCES})
    target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/core)
    target_compile_options(${name} PRIVATE -fsanitize=fuzzer,address,undefined -g)
    target_link_options(${name} PRIVATE -fsanitize=fuzzer,address,undefined)
  endforeach()
endif()
