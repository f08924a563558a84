<mujoco model="two_actuators">
  <worldbody>
    <body name="cart">
      <joint name="slide" type="slide" axis="1 0 0"/>
      <inertial pos="0 0 0" mass="1" diaginertia="0.001 0.001 0.001"/>
      <body name="rod">
        <joint name="hinge" type="hinge" axis="0 1 0"/>
        <inertial pos="0 0 0.05" mass="1" diaginertia="8.3333e-4 8.3333e-4 1e-10"/>
      </body>
    </body>
  </worldbody>
  <actuator><motor joint="slide"/><motor joint="hinge"/></actuator>
</mujoco>
