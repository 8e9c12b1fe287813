<!-- The arm of arm.urdf as MJCF (hand-written for ftsmc's tests): joints named without the URDF's "arm_"
     prefix, a gripper finger the URDF does not have (massless enough not to matter: locked by ftsmc),
     position servos with force ranges (replaced by torque motors), rotor inertia and damping as MuJoCo
     models them. -->
<mujoco model="arm">
  <compiler angle="radian" autolimits="true"/>
  <option integrator="implicitfast" timestep="0.002"/>
  <default>
    <joint armature="0.05" damping="0.5"/>
    <position kp="200" kv="20"/>
  </default>
  <worldbody>
    <body name="upper" pos="0 0 0.1">
      <inertial pos="0 0 0.05" mass="1.2" fullinertia="0.004 0.005 0.002 0.0001 0 0"/>
      <joint name="shoulder_pan" axis="0 0 1" range="-3 3"/>
      <geom type="capsule" size="0.03" fromto="0 0 0 0 0 0.1"/>
      <body name="lower" pos="0 0 0.1">
        <inertial pos="0.15 0 0" mass="0.8" fullinertia="0.001 0.006 0.006 0 0 0"/>
        <joint name="shoulder_lift" axis="0 1 0" range="-2 2"/>
        <geom type="capsule" size="0.025" fromto="0 0 0 0.3 0 0"/>
        <body name="fore" pos="0.3 0 0">
          <inertial pos="0.12 0 0" mass="0.5" fullinertia="0.0005 0.003 0.003 0 0 0"/>
          <joint name="elbow" axis="0 1 0" range="-2.5 2.5" armature="0.02" damping="0.2"/>
          <geom type="capsule" size="0.02" fromto="0 0 0 0.24 0 0"/>
          <body name="finger" pos="0.24 0 0">
            <inertial pos="0 0 0" mass="1e-9" diaginertia="1e-12 1e-12 1e-12"/>
            <joint name="finger" type="slide" axis="0 1 0" range="0 0.04"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position name="servo_pan" joint="shoulder_pan" forcerange="-40 40"/>
    <position name="servo_lift" joint="shoulder_lift" forcerange="-40 40"/>
    <position name="servo_elbow" joint="elbow" forcerange="-20 20"/>
    <position name="servo_finger" joint="finger" forcerange="-5 5"/>
  </actuator>
</mujoco>
