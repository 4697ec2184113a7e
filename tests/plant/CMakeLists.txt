# src/plant: the disturbance generator added at the plant input.
pdr_add_test(plant_disturbance_test disturbance_test.cpp LIBS pdr::plant)
