<?xml version="1.0" encoding="UTF-8"?>
<!-- SROS 2 access-control policy for robot1's convoy_node (docs/security.md),
     the fleet of config/paper_2d_experiment.yaml: robot1..robot3 in namespaces
     /robot1.. /robot3, the target on /target/pose. Not tested here (no sros2):
       ros2 security create_permission ~/convoy_keystore /convoy/robot1 sros2_policy_robot1.xml
     Write one such file per robot (replace robot1, list the other robots). -->
<policy version="0.2.0">
  <enclaves>
    <enclave path="/convoy/robot1">
      <profiles>
        <profile ns="/robot1" node="convoy_node">
          <topics subscribe="ALLOW">
            <topic>odom</topic>
            <topic>/robot2/odom</topic>
            <topic>/robot3/odom</topic>
            <topic>/robot2/convoy/desired_velocity</topic>
            <topic>/robot3/convoy/desired_velocity</topic>
            <topic>/target/pose</topic>
            <topic>convoy/enable</topic>
            <topic>/convoy/enable</topic>
            <topic>/parameter_events</topic>
            <topic>/clock</topic>
          </topics>
          <topics publish="ALLOW">
            <topic>cmd_vel</topic>
            <topic>convoy/desired_velocity</topic>
            <topic>convoy/target_velocity_estimate</topic>
            <topic>convoy/state</topic>
            <topic>convoy/markers</topic>
            <topic>/diagnostics</topic>
            <topic>/rosout</topic>
            <topic>/parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>~/get_type_description</service>
          </services>
        </profile>
      </profiles>
    </enclave>
  </enclaves>
</policy>
