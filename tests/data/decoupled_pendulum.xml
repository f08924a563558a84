<!-- A cart with a pendulum that swings about the x axis: the cart's force never reaches the
     pendulum, so b_pendulum = 0 at every state and the control law is undefined. -->
<mujoco model="decoupled_pendulum">
  <option timestep="0.001" integrator="RK4"><flag contact="disable"/></option>
  <custom>
    <text name="hsmc:coordinates" data="pendulum cart"/>
    <numeric name="hsmc:map" size="4" data="0 1  1 0"/>
  </custom>
  <worldbody>
    <body name="cart">
      <joint name="slide" type="slide" axis="1 0 0"/>
      <inertial pos="0 0 0" mass="1" diaginertia="0.001 0.001 0.001"/>
      <body name="rod">
        <joint name="hinge" type="hinge" axis="1 0 0"/>
        <inertial pos="0 0 0.05" mass="1" diaginertia="8.3333e-4 8.3333e-4 1e-10"/>
      </body>
    </body>
  </worldbody>
  <actuator><motor joint="slide"/></actuator>
</mujoco>
