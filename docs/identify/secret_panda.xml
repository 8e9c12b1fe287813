<mujoco model="ftsmc">
  <compiler angle="radian"/>

  <worldbody>
    <body name="body_panda_joint1" pos="0 0 0.333">
      <inertial pos="0.003875 0.002081 -0.04762" quat="0.711549 0.00634354 -0.0131122 0.702485" mass="4.97068" diaginertia="0.707137 0.703435 0.00852456"/>
      <joint name="panda_joint1" armature="0.3" damping="1.5" frictionloss="0.8" limited="false"/>
      <body name="body_panda_joint2" quat="0.707107 -0.707107 0 0">
        <inertial pos="-0.003141 -0.02872 0.003495" quat="-0.168175 0.828366 -0.122878 0.520027" mass="0.646926" diaginertia="0.0310326 0.0283001 0.00273425"/>
        <joint name="panda_joint2" armature="0.25" damping="1.2" frictionloss="0.7" limited="false"/>
        <body name="body_panda_joint3" pos="0 -0.316 0" quat="0.707107 0.707107 0 0">
          <inertial pos="0.027518 0.039252 -0.066502" quat="0.662769 -0.00678333 0.252053 0.705096" mass="3.2286" diaginertia="0.0415014 0.0414793 0.00124635"/>
          <joint name="panda_joint3" armature="0.2" damping="1" frictionloss="0.6" limited="false"/>
          <body name="body_panda_joint4" pos="0.0825 0 0" quat="0.707107 0.707107 0 0">
            <inertial pos="-0.05317 0.104419 0.027454" quat="0.65058 0.529822 -0.0962034 0.535518" mass="3.5879" diaginertia="0.0349596 0.0281483 0.0106201"/>
            <joint name="panda_joint4" armature="0.18" damping="0.8" frictionloss="0.5" limited="false"/>
            <body name="body_panda_joint5" pos="-0.0825 0.384 0" quat="0.707107 -0.707107 0 0">
              <inertial pos="-0.011953 0.041065 -0.038437" quat="0.987313 -0.0121953 0.0719187 -0.141037" mass="1.22595" diaginertia="0.0367625 0.0288531 0.00803437"/>
              <joint name="panda_joint5" armature="0.12" damping="0.5" frictionloss="0.4" limited="false"/>
              <body name="body_panda_joint6" quat="0.707107 0.707107 0 0">
                <inertial pos="0.060149 -0.014117 -0.010517" quat="0.101075 0.59332 0.0287227 0.798079" mass="1.66656" diaginertia="0.00584276 0.00431037 0.00159787"/>
                <joint name="panda_joint6" armature="0.1" damping="0.4" frictionloss="0.3" limited="false"/>
                <body name="body_panda_joint7" pos="0.088 0 0" quat="0.707107 0.707107 0 0">
                  <inertial pos="0.00172087 0.00136035 0.100485" quat="0.992541 -0.0632996 0.0386017 0.0967774" mass="1.49552" diaginertia="0.0166696 0.014155 0.00648947"/>
                  <joint name="panda_joint7" armature="0.08" damping="0.3" frictionloss="0.2" limited="false"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
