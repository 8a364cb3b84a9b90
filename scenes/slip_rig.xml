<!--
  Slip rig: the paper's section III-A1 set-up (CoppeliaSim there, MuJoCo here).

  Task Description
    A rotary motor presses a compliant pad, through an 8 cm lever, onto the top face of a
    prismatic block (0.15 x 0.04 x 0.04 m, the assembly blocks' size). The block sits on a
    slide joint along world x and is driven by a stiff position servo: it is held still, then
    moved at a constant speed so that the pad, which first sticks and shears, breaks away and
    slides. A touch sensor on the pad reads the true normal force that the load-cell model
    (bt_assembly/sim/load_cell.py) turns into the 250 Hz and 20 Hz streams.

  Mechanism (why a lever and not a straight press)
    The hinge axis (world y) is `lever_offset` = 20 mm above the contact and the motor holds a
    constant torque tau = N0 * L (L = 80 mm). Moment balance about the hinge gives
        N = (tau - d * F_t) / L,
    so, while the pad sticks and the tangential force F_t builds up, the normal force falls; at
    breakaway F_t drops from mu_s * N to mu_k * N (static/kinetic switch, friction.py) and N
    steps back up; while sliding F_t = mu_k * N and N is flat. That change of slope and the step
    are physical; they scale with d / L = 0.25 and vanish when the pad is moved level with the
    hinge (rig.py's `lever_offset_m = 0`, the ablation).

  Compliance
    The pad (50 g, 8 mm sphere: a rubber fingertip dome) hangs from the lever tip on two slide
    joints with springs: shear along x (pad_x, 2000 N/m) and normal along z (pad_z, 5000 N/m),
    both damped near critical. The block servo (kp 5000 N/m) is in series with the shear spring.
    Every body but the block is gravity-compensated (gravcomp), so the normal force is set by the
    motor alone, down to the paper's 0.02 N.

  Contact
    Only the explicit <pair> between pad and block collides (every geom has contype 0), so the
    pair's friction is exactly what rig.py sets (MuJoCo would otherwise take the larger of the two
    geoms' values). Elliptic cone and solref 0.02 1 follow Coulomb (tangential / (mu N) =
    0.99-1.00 while sliding, measured here; the pyramidal cone does not). impratio is 30, not
    the prototype's 10: at 10 the stuck contact crept at 1.2 mm/s at 97 % of mu N (N = 5 N,
    mu = 0.8), above the 1 mm/s slip threshold, so onset was declared at 0.79 mu N; at 30 the
    creep is 0.4 mm/s there and breakaway is at mu N across the grid (100 gives 0.1 mm/s and
    the same results). solimp 0.95 0.99 keeps the penetration small for the light pad.

  Randomizations
    None in this file: rig.py sets friction, torque, drive, compliance and contact parameters
    per case (RigCase) on a copy of the compiled model.

  Success Conditions
    None (a measurement rig): rig.py labels relative motion from block and pad kinematics.
-->
<mujoco model="slip_rig">
  <compiler angle="radian" autolimits="true"/>

  <option timestep="0.001" integrator="implicitfast" cone="elliptic" impratio="30"
          gravity="0 0 -9.81"/>

  <default>
    <geom contype="0" conaffinity="0" solref="0.02 1"/>
    <joint armature="0" frictionloss="0"/>
  </default>

  <visual>
    <global offwidth="800" offheight="600"/>
  </visual>

  <worldbody>
    <light pos="0 -0.4 0.6" dir="0 0.6 -1"/>
    <geom name="floor" type="plane" size="0.3 0.3 0.01" rgba="0.85 0.85 0.85 1"/>

    <!-- Prismatic block on a slide along x; its z is fixed by the joint, so the pad's normal
         force is reacted by the slide, not by a table contact. -->
    <body name="block" pos="0 0 0.02">
      <joint name="block_x" type="slide" axis="1 0 0" damping="0" range="-0.06 0.06"/>
      <geom name="block" type="box" size="0.075 0.02 0.02" mass="0.1" rgba="0.1 0.1 0.1 1"/>
      <site name="block_top" pos="0 0 0.02" size="0.002"/>
    </body>

    <!-- Lever: hinge at x = -0.08, 20 mm above the contact plane (the block's top, z = 0.04);
         the pad sphere (radius 8 mm) hangs 12 mm below the hinge axis at the lever tip. -->
    <body name="lever" pos="-0.08 0 0.06" gravcomp="1">
      <joint name="lever_hinge" type="hinge" axis="0 1 0" damping="0.002" range="-0.5 0.5"/>
      <geom name="lever_arm" type="capsule" fromto="0 0 0 0.08 0 0" size="0.004" mass="0.02"
            rgba="0.6 0.6 0.7 1"/>
      <geom name="lever_hub" type="cylinder" fromto="0 -0.01 0 0 0.01 0" size="0.008"
            mass="0.01" rgba="0.4 0.4 0.5 1"/>
      <body name="pad_mount" pos="0.08 0 -0.012" gravcomp="1">
        <geom name="pad_stem" type="capsule" fromto="0 0 0.012 0 0 0.006" size="0.003"
              mass="0.001" rgba="0.6 0.6 0.7 1"/>
        <body name="pad" pos="0 0 0" gravcomp="1">
          <joint name="pad_x" type="slide" axis="1 0 0" stiffness="2000" damping="12"
                 range="-0.01 0.01"/>
          <joint name="pad_z" type="slide" axis="0 0 1" stiffness="5000" damping="20"
                 range="-0.01 0.01"/>
          <geom name="pad" type="sphere" size="0.008" mass="0.05" rgba="0.8 0.3 0.2 1"/>
          <site name="pad_site" type="sphere" size="0.0095" rgba="0 0 0 0"/>
        </body>
      </body>
    </body>
  </worldbody>

  <contact>
    <pair name="pad_block" geom1="pad" geom2="block" condim="3"
          friction="0.5 0.5 0.005 0.0001 0.0001" solref="0.02 1" solimp="0.95 0.99 0.001"/>
  </contact>

  <actuator>
    <!-- ctrl = hinge torque in N m; positive presses the pad down (rotation about +y takes +x
         to -z). rig.py sets ctrl = N0 * L. -->
    <motor name="press" joint="lever_hinge" gear="1" ctrlrange="-1 1"/>
    <!-- Block drive: stiff position servo; ctrl = block x reference in m. -->
    <position name="drive" joint="block_x" kp="5000" kv="60" ctrlrange="-0.06 0.06"/>
  </actuator>

  <sensor>
    <touch name="pad_touch" site="pad_site"/>
  </sensor>
</mujoco>
