# pdr::control: the blocks of Fig. 2 and their composition. std + Eigen only.
add_library(pdr_control
  transfer_function.cpp discretize.cpp linear_filter.cpp delay_line.cpp plant_model.cpp
  integral_filter.cpp comb_filter.cpp saturation.cpp stabilizer.cpp design.cpp tuning.cpp
  stability.cpp reference_schedule.cpp reference_profile.cpp speed_from_position.cpp relay_feedback.cpp identification_experiment.cpp u2_path.cpp controller_design.cpp controller.cpp robustness.cpp)
add_library(pdr::control ALIAS pdr_control)
target_include_directories(pdr_control PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(pdr_control PUBLIC pdr::common Eigen3::Eigen)
pdr_target_defaults(pdr_control)
