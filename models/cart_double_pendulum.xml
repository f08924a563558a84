<!--
  The plant of Qian, Liu & Yi (2009), section 4: a cart on a frictionless rail carrying two
  serially hinged inverted pendulums. The paper never prints its model;
  docs/paper-model.md identifies it: thin uniform rods of FULL length l = 0.1 m,
  m1 = m2 = 1 kg, centre of mass at l/2, inertia m l^2 / 12 about the centre of mass; M = 1 kg.

  Mass properties come only from the explicit <inertial> elements. The geoms are for drawing:
  they carry no mass (mass="0") and never collide (contacts are disabled).

  MuJoCo's nested hinges are RELATIVE angles; the paper's x3 is the upper rod's ABSOLUTE angle.
  The linear map from MuJoCo's qpos to the paper's coordinates is declared here, in <custom>,
  so that the model carries its own meaning (see hsmc_mj/plant.py):
    rows = paper coordinates (x1, x3, x5), columns = qpos (cart, hinge1, hinge2).
-->
<mujoco model="cart_double_pendulum">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="0.001" integrator="RK4" gravity="0 0 -9.81">
    <flag contact="disable"/>
  </option>

  <custom>
    <text name="hsmc:coordinates" data="lower upper cart"/>
    <numeric name="hsmc:map" size="9" data="0 1 0   0 1 1   1 0 0"/>
  </custom>

  <visual>
    <global offwidth="1280" offheight="720"/>
  </visual>

  <default>
    <geom contype="0" conaffinity="0" mass="0"/>
    <default class="rod">
      <geom type="capsule" size="0.006" rgba="0.85 0.45 0.15 1"/>
    </default>
  </default>

  <worldbody>
    <light pos="0 -1 1.5" dir="0 1 -1"/>
    <geom name="floor" type="plane" size="2 1 0.01" pos="0 0 -0.06" rgba="0.9 0.9 0.9 1"/>
    <geom name="rail" type="box" size="1.5 0.006 0.006" pos="0 0 -0.03" rgba="0.4 0.4 0.45 1"/>
    <camera name="side" pos="0 -0.8 0.08" xyaxes="1 0 0 0 0 1"/>

    <body name="cart">
      <joint name="slide" type="slide" axis="1 0 0"/>
      <inertial pos="0 0 0" mass="1" diaginertia="0.001 0.001 0.001"/>
      <geom name="cart" type="box" size="0.04 0.025 0.02" pos="0 0 -0.01" rgba="0.2 0.35 0.7 1"/>

      <body name="lower_rod">
        <joint name="hinge1" type="hinge" axis="0 1 0"/>
        <!-- thin uniform rod, full length 0.1 m: I_cm = m l^2 / 12 = 8.3333e-4 kg m^2 -->
        <inertial pos="0 0 0.05" mass="1" diaginertia="8.333333333333333e-4 8.333333333333333e-4 1e-10"/>
        <geom name="lower_rod" class="rod" fromto="0 0 0 0 0 0.1"/>

        <body name="upper_rod" pos="0 0 0.1">
          <joint name="hinge2" type="hinge" axis="0 1 0"/>
          <inertial pos="0 0 0.05" mass="1" diaginertia="8.333333333333333e-4 8.333333333333333e-4 1e-10"/>
          <geom name="upper_rod" class="rod" fromto="0 0 0 0 0 0.1" rgba="0.9 0.7 0.2 1"/>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- u > 0 pushes the cart toward +x; unbounded, as in the paper -->
    <motor name="cart_force" joint="slide" gear="1"/>
  </actuator>
</mujoco>
