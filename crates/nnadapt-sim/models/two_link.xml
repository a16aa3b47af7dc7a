<!--
The paper's two-link arm (docs/method.md §1.1) as MJCF, for MuJoCo: point masses m1 = m2 = 1 kg at the ends
of massless links l1 = l2 = 1 m, hinges about y, pointing up at q = 0. Joint angles are relative
(theta1 = q1, theta2 = q2 - q1; models/README.md). MuJoCo needs a non-zero rotational inertia for
a moving body: each point mass carries 1e-9 kg m^2, which changes M by 1e-9 relative.
No damping, armature or friction: everything unmodelled is added by the scenario.
MIT licence, as nnadapt.
-->
<mujoco model="two_link">
  <compiler angle="radian" autolimits="true" />
  <option gravity="0 0 -9.81" integrator="RK4" timestep="0.001">
    <flag contact="disable" />
  </option>
  <worldbody>
    <body name="link1" pos="0 0 0">
      <joint name="joint1" type="hinge" axis="0 1 0" />
      <inertial pos="0 0 1" mass="1" diaginertia="1e-9 1e-9 1e-9" />
      <body name="link2" pos="0 0 1">
        <joint name="joint2" type="hinge" axis="0 1 0" />
        <inertial pos="0 0 1" mass="1" diaginertia="1e-9 1e-9 1e-9" />
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="u1" joint="joint1" />
    <motor name="u2" joint="joint2" />
  </actuator>
</mujoco>
