<?xml version="1.0" encoding="UTF-8"?>
<!-- SROS 2 access-control policy for robot1's convoy_node (README, "Security").
     Not tested on this machine (no sros2 here): generate the permissions with
       ros2 security create_permission ~/convoy_keystore /convoy/robot1 config/sros2_policy_robot1.xml
     and write one such file per robot (replace robot1; list the fleet's odometry topics). -->
<policy version="0.2.0">
  <enclaves>
    <enclave path="/convoy/robot1">
      <profiles>
        <profile ns="/" node="convoy_robot1">
          <topics subscribe="ALLOW">
            <topic>robot1/odom</topic>
            <topic>robot2/odom</topic>
            <topic>robot3/odom</topic>
            <topic>target/pose</topic>
            <topic>parameter_events</topic>
          </topics>
          <topics publish="ALLOW">
            <topic>robot1/cmd_vel</topic>
            <topic>robot1/convoy/desired_velocity</topic>
            <topic>robot1/convoy/target_velocity_estimate</topic>
            <topic>diagnostics</topic>
            <topic>rosout</topic>
            <topic>parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
          </services>
        </profile>
      </profiles>
    </enclave>
  </enclaves>
</policy>
