<!--
  UFactory xArm-7 with a two-jaw parallel gripper: mesh-free, on the real kinematic chain.

  Include it at the top level of a scene, right under <mujoco>:  <include file="xarm7.xml"/>
  The including scene owns <compiler>, <option> and the floor/table; it must set
  <compiler angle="radian"/> (joint ranges below are in radians; bt_assembly.sim.kinematics checks it)
  and should use integrator="implicitfast", timestep 0.002, cone="elliptic".

  Sources (see /work/shared/reference/xarm7-kinematics.md):
  - chain, joint axes and ranges, masses and COMs: UFactory's xArm ROS description (BSD-3) as
    used by the MuJoCo Menagerie model ufactory_xarm7; principal inertias and their frames are
    Menagerie's values. Geometry is primitive capsules/cylinders/boxes sized by eye.
  - armature 0.1, frictionloss 1 N m, damping 10/5/2 N m s/rad and the position servos
    (kp/kv/forcerange) are those of the public model.
  - link_base sits at the world origin (the real robot often stands on a 0.12 m pedestal);
    a scene puts its table top at the height it wants relative to the base.

  Gripper: a simplification of the real four-bar gripper (one motor, 85 mm stroke) as two coupled
  prismatic jaws, 0 to 0.0425 m opening each, position-controlled like UFactory's. Each jaw is a
  servo (1000 N/m per jaw) in series with a compliant pad (slide joint, 3000 N/m spring), so the
  grip force on a rigid object is about (1000*3000/4000) N/m = 750 N/m times how far the command
  closes past contact (per jaw); see prototype-findings.md ("Gripper pushing a 3 kg box").

  Collision bits (contype/conaffinity):
  - bit 0 (value 1): MuJoCo's default; the scene's objects and table (blocks use 1/1).
  - arm links (class xarm_link): contype 0, conaffinity 0: visual only; they collide with
    nothing (IK does not plan around the arm's own links or the table).
  - gripper housing, fingers and pads (class xarm_gripper_col): contype 2, conaffinity 1: they
    collide with every geom whose contype has bit 0 (blocks, table), never with each other or the
    arm (2 & 1 = 0). Pads have priority 1, so a pad's friction/solref/solimp win over the
    object's in a contact; a scene that wants a specific pair value uses <pair>.

  Frames: the tool frame (site tcp, 0.172 m from the flange on the tool axis) has z along the
  tool axis (pointing out of the gripper), y along the jaw opening direction (left jaw at +y),
  x = y cross z. At q = 0 the tool points straight down with tool x = world -x.

  Names: bodies link_base, link1..link7, gripper_base, left_finger, right_finger,
  left_pad_body, right_pad_body; joints joint1..joint7, left_finger, right_finger (jaw openings,
  m), left_pad_slide, right_pad_slide (pad compression, m); actuators act1..act7, gripper;
  tendon gripper_opening; equality finger_coupling; sites flange, tcp, load_cell_site;
  sensors load_cell (touch, N) and left_pad_contacts (contact: found, force);
  camera wrist_cam; colliding geoms gripper_housing,
  left_finger_plate, right_finger_plate, left_pad, right_pad (the rest are visual shells);
  default classes xarm, xarm_size1..3, xarm_link, xarm_joint_cap, xarm_gripper_col, xarm_pad,
  xarm_jaw, xarm_pad_slide.
-->
<mujoco>
  <default>
    <default class="xarm">
      <joint axis="0 0 1" armature="0.1" frictionloss="1" range="-6.28319 6.28319"/>
      <position ctrlrange="-6.28319 6.28319"/>
      <site group="4" rgba="1 0 0 1" size="0.002"/>
      <default class="xarm_size1">
        <joint damping="10"/>
        <position kp="1500" kv="150" forcerange="-50 50"/>
      </default>
      <default class="xarm_size2">
        <joint damping="5"/>
        <position kp="1000" kv="100" forcerange="-30 30"/>
      </default>
      <default class="xarm_size3">
        <joint damping="2"/>
        <position kp="800" kv="80" forcerange="-20 20"/>
      </default>
      <!-- Visual-only link shells: no contacts, no mass (bodies carry explicit <inertial>). -->
      <default class="xarm_link">
        <geom type="capsule" contype="0" conaffinity="0" group="2" mass="0"
              rgba="0.92 0.92 0.93 1"/>
        <default class="xarm_joint_cap">
          <geom type="cylinder" rgba="0.78 0.78 0.80 1"/>
        </default>
      </default>
      <default class="xarm_gripper_col">
        <geom type="box" contype="2" conaffinity="1" group="0" mass="0" rgba="0.30 0.30 0.32 1"/>
        <default class="xarm_pad">
          <!-- Pad contact: condim 4 (tangential + torsional friction; the scene sets the
               elliptic cone). friction 1.0 as in the public model's pads; solref 0.02 s time
               constant (DESIGN.md Simulation: cut sliding chatter, Coulomb-accurate);
               solimp from the public model's pads. -->
          <geom condim="4" friction="1.0 0.005 0.0001" priority="1" solref="0.02 1"
                solimp="0.95 0.99 0.001" size="0.015 0.003 0.0125" rgba="0.08 0.08 0.08 1"/>
        </default>
      </default>
      <!-- Jaw joints: slide along the gripper's y (opening) axis, 0 = jaws touching. -->
      <default class="xarm_jaw">
        <joint type="slide" range="0 0.0425" armature="0.005" damping="2" frictionloss="0"/>
      </default>
      <!-- Pad compliance: 3000 N/m spring (prototype-findings.md), positive = pad pushed into
           the finger. Damping 12 N s/m is about 0.6 of critical for the 0.03 kg pad + armature.
           The lower limit sits below the spring's rest so the spring, not the limit, holds the
           unloaded pad. -->
      <default class="xarm_pad_slide">
        <joint type="slide" range="-0.002 0.008" stiffness="3000" springref="0" damping="12"
               armature="0.02" frictionloss="0"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="link_base" pos="0 0 0" childclass="xarm">
      <inertial pos="-0.021131 -0.0016302 0.056488" quat="0.696843 0.20176 0.10388 0.680376"
                mass="0.88556" diaginertia="0.00382023 0.00335282 0.00167725"/>
      <geom class="xarm_joint_cap" name="link_base_shell" size="0.066"
            fromto="0 0 0 0 0 0.125"/>

      <body name="link1" pos="0 0 0.267" gravcomp="1">
        <inertial pos="-0.0002 0.02905 -0.01233" quat="0.978953 -0.202769 -0.00441617 -0.0227264"
                  mass="2.382" diaginertia="0.00569127 0.00533384 0.00293865"/>
        <joint name="joint1" class="xarm_size1"/>
        <geom class="xarm_link" name="link1_shell" type="cylinder" size="0.056"
              fromto="0 0 -0.142 0 0 0"/>
        <!-- joint2 housing: joint2's axis is link1's y. -->
        <geom class="xarm_joint_cap" name="link1_shoulder" size="0.058" fromto="0 -0.062 0 0 0.062 0"/>

        <body name="link2" quat="1 -1 0 0" gravcomp="1">
          <inertial pos="0.00022 -0.12856 0.01735" quat="0.50198 0.86483 -0.00778841 0.00483285"
                    mass="1.869" diaginertia="0.00959898 0.00937717 0.00201315"/>
          <joint name="joint2" class="xarm_size1" range="-2.059 2.0944"/>
          <!-- lower upper-arm: along link2's -y towards link3 -->
          <geom class="xarm_link" name="link2_shell" size="0.047" fromto="0 0 0 0 -0.17 0"/>

          <body name="link3" pos="0 -0.293 0" quat="1 1 0 0" gravcomp="1">
            <inertial pos="0.0466 -0.02463 -0.00768" quat="0.913819 0.289775 0.281481 -0.0416455"
                      mass="1.6383" diaginertia="0.00351721 0.00294089 0.00195868"/>
            <joint name="joint3" class="xarm_size2"/>
            <!-- upper upper-arm along link3's z, then the elbow offset (0.0525 m along x) -->
            <geom class="xarm_link" name="link3_shell" size="0.045" fromto="0 0 -0.123 0 0 0"/>
            <geom class="xarm_link" name="link3_elbow" size="0.045" fromto="0 0 0 0.0525 0 0"/>
            <!-- joint4 housing: joint4's axis is link3's -y. -->
            <geom class="xarm_joint_cap" name="link3_elbow_cap" size="0.05"
                  fromto="0.0525 -0.055 0 0.0525 0.055 0"/>

            <body name="link4" pos="0.0525 0 0" quat="1 1 0 0" gravcomp="1">
              <inertial pos="0.07047 -0.11575 0.012" quat="0.422108 0.852026 -0.126025 0.282832"
                        mass="1.7269" diaginertia="0.00657137 0.00647948 0.00186763"/>
              <joint name="joint4" class="xarm_size2" range="-0.19198 3.927"/>
              <!-- forearm: 0.0775 m along x, then 0.3425 m along -y to the wrist (link5) -->
              <geom class="xarm_link" name="link4_knee" size="0.045" fromto="0 0 0 0.0775 0 0"/>
              <geom class="xarm_link" name="link4_shell" size="0.042"
                    fromto="0.0775 0 0 0.0775 -0.22 0"/>

              <body name="link5" pos="0.0775 -0.3425 0" quat="1 1 0 0" gravcomp="1">
                <inertial pos="-0.00032 0.01604 -0.026"
                          quat="0.999311 -0.0304457 0.000577067 0.0212082"
                          mass="1.3203" diaginertia="0.00534729 0.00499076 0.0013489"/>
                <joint name="joint5" class="xarm_size2"/>
                <!-- lower forearm along link5's -z (link5's z points from elbow to wrist) -->
                <geom class="xarm_link" name="link5_shell" size="0.042" fromto="0 0 -0.125 0 0 0"/>
                <!-- joint6 housing: joint6's axis is link5's -y. -->
                <geom class="xarm_joint_cap" name="link5_wrist_cap" size="0.045"
                      fromto="0 -0.05 0 0 0.05 0"/>

                <body name="link6" quat="1 1 0 0" gravcomp="1">
                  <inertial pos="0.06469 0.03278 0.02141" quat="-0.217672 0.772419 0.16258 0.574069"
                            mass="1.325" diaginertia="0.00245421 0.00221646 0.00107273"/>
                  <joint name="joint6" class="xarm_size3" range="-1.69297 3.14159"/>
                  <!-- wrist: 0.076 m along x, then 0.097 m along y (the tool axis) to link7 -->
                  <geom class="xarm_link" name="link6_shell" size="0.04" fromto="0 0 0 0.076 0 0"/>
                  <geom class="xarm_joint_cap" name="link6_j7_cap" size="0.042"
                        fromto="0.076 -0.01 0 0.076 0.07 0"/>

                  <body name="link7" pos="0.076 0.097 0" quat="1 -1 0 0" gravcomp="1">
                    <inertial pos="0 -0.00677 -0.01098" quat="0.487612 0.512088 -0.512088 0.487612"
                              mass="0.17" diaginertia="0.000132176 9.3e-05 5.85236e-05"/>
                    <joint name="joint7" class="xarm_size3"/>
                    <geom class="xarm_link" name="link7_flange" type="cylinder" size="0.04"
                          fromto="0 0 -0.027 0 0 0"/>
                    <site name="flange" pos="0 0 0"/>

                    <!-- Gripper base: Rz(180 deg) on the flange, as in the public description. -->
                    <body name="gripper_base" quat="0 0 0 1" gravcomp="1">
                      <inertial pos="-0.00065489 -0.0018497 0.048028"
                                quat="0.997403 -0.0717512 -0.0061836 0.000477479"
                                mass="0.54156" diaginertia="0.000471093 0.000332307 0.000254799"/>
                      <geom class="xarm_link" name="gripper_mount" type="cylinder" size="0.04"
                            fromto="0 0 0 0 0 0.012"/>
                      <geom class="xarm_gripper_col" name="gripper_housing" size="0.028 0.05 0.04"
                            pos="0 0 0.052"/>
                      <!-- RealSense D435i-like body (90 x 25 x 25 mm) on a bracket, 75 mm off the
                           tool axis along tool +x (perpendicular to the jaw motion). -->
                      <geom class="xarm_link" name="wrist_cam_bracket" type="box"
                            size="0.025 0.01 0.006" pos="0.045 0 0.045" rgba="0.3 0.3 0.32 1"/>
                      <geom class="xarm_link" name="wrist_cam_body" type="box"
                            size="0.0125 0.045 0.0125" pos="0.075 0 0.05" rgba="0.15 0.15 0.17 1"/>
                      <!-- Eye-in-hand camera, looking along the tool axis (tool +z), so it looks
                           down at the table when the tool points down.
                           Intrinsics: RealSense D435i-like color stream at 640 x 480 with
                           fx = fy = 615 px (prototype-findings.md: 605-615 px), cx = 320,
                           cy = 240. MuJoCo's fovy is the vertical field of view in degrees:
                           fovy = 2*atan(240/615) = 42.6358 deg (horizontal 2*atan(320/615) =
                           54.98 deg). Render at 640 x 480 to get those intrinsics.
                           Frame: MuJoCo camera axes (x right, y up, looks along -z):
                           image right = tool -y, image up = tool -x (away from the base when the
                           tool points down at yaw 0). OpenCV's camera frame (x right, y down,
                           z forward) is this frame rotated by diag(1, -1, -1).
                           At 75 mm off axis, the fingers (within 15 mm of the axis in x, 28 to
                           120 mm in front of the lens) stay beyond the 21.3 deg half-fovy. -->
                      <camera name="wrist_cam" pos="0.075 0 0.064" xyaxes="0 -1 0 -1 0 0"
                              fovy="42.6358"/>
                      <site name="tcp" pos="0 0 0.172"/>

                      <!-- Jaws: the finger body's origin is on the pad's contact face at TCP
                           height; joint value = that face's distance from the tool axis. -->
                      <body name="left_finger" pos="0 0 0.172" gravcomp="1">
                        <inertial pos="0 0.01 -0.03" mass="0.08"
                                  diaginertia="6e-5 6e-5 1e-5"/>
                        <joint name="left_finger" class="xarm_jaw" axis="0 1 0"/>
                        <geom class="xarm_gripper_col" name="left_finger_plate"
                              size="0.012 0.004 0.04625" pos="0 0.010 -0.03375"/>
                        <body name="left_pad_body" gravcomp="1">
                          <inertial pos="0 0.003 0" mass="0.01" diaginertia="1e-6 1e-6 1e-6"/>
                          <joint name="left_pad_slide" class="xarm_pad_slide" axis="0 1 0"/>
                          <geom class="xarm_pad" name="left_pad" pos="0 0.003 0"/>
                          <!-- Uni-axial fingertip load cell: a touch sensor sums the normal
                               force of contacts on this body whose point lies in the site box,
                               which straddles the pad's contact face (y = 0). -->
                          <site name="load_cell_site" type="box" size="0.016 0.003 0.0135"
                                pos="0 0 0" rgba="1 0.3 0 0.3"/>
                        </body>
                      </body>
                      <body name="right_finger" pos="0 0 0.172" gravcomp="1">
                        <inertial pos="0 -0.01 -0.03" mass="0.08"
                                  diaginertia="6e-5 6e-5 1e-5"/>
                        <joint name="right_finger" class="xarm_jaw" axis="0 -1 0"/>
                        <geom class="xarm_gripper_col" name="right_finger_plate"
                              size="0.012 0.004 0.04625" pos="0 -0.010 -0.03375"/>
                        <body name="right_pad_body" gravcomp="1">
                          <inertial pos="0 -0.003 0" mass="0.01" diaginertia="1e-6 1e-6 1e-6"/>
                          <joint name="right_pad_slide" class="xarm_pad_slide" axis="0 -1 0"/>
                          <geom class="xarm_pad" name="right_pad" pos="0 -0.003 0"/>
                        </body>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <tendon>
    <!-- Mean jaw opening (m): 0.5 * left + 0.5 * right. With the jaws coupled, a tendon force F
         presses each jaw on an object with F / 2. -->
    <fixed name="gripper_opening">
      <joint joint="left_finger" coef="0.5"/>
      <joint joint="right_finger" coef="0.5"/>
    </fixed>
  </tendon>

  <equality>
    <joint name="finger_coupling" joint1="left_finger" joint2="right_finger"
           polycoef="0 1 0 0 0" solref="0.005 1"/>
  </equality>

  <actuator>
    <position name="act1" class="xarm_size1" joint="joint1"/>
    <position name="act2" class="xarm_size1" joint="joint2" ctrlrange="-2.059 2.0944"/>
    <position name="act3" class="xarm_size2" joint="joint3"/>
    <position name="act4" class="xarm_size2" joint="joint4" ctrlrange="-0.19198 3.927"/>
    <position name="act5" class="xarm_size2" joint="joint5"/>
    <position name="act6" class="xarm_size3" joint="joint6" ctrlrange="-1.69297 3.14159"/>
    <position name="act7" class="xarm_size3" joint="joint7"/>
    <!-- ctrl = commanded opening of ONE jaw (m), 0 = closed. kp 2000 N/m on the mean opening is
         1000 N/m per jaw (each jaw gets half the tendon force). kv 30 N s/m is about 0.8 of
         critical for the coupled jaws (2 x 0.09 kg). forcerange +-50 N on the tendon = 25 N per
         jaw (assumed; the public model uses +-50 on its tendon too). -->
    <position name="gripper" class="xarm" tendon="gripper_opening" kp="2000" kv="30"
              ctrlrange="0 0.0425" forcerange="-50 50"/>
  </actuator>

  <sensor>
    <touch name="load_cell" site="load_cell_site"/>
    <!-- The left pad's contact forces, each in its contact frame (normal, then the two
         tangential components), for the load cell's shear coupling: MuJoCo gathers them in
         the step instead of a scan of the contact list in Python. Up to 16 contacts; the
         world scans the list itself when more are found. -->
    <contact name="left_pad_contacts" geom1="left_pad" num="16" data="found force"/>
  </sensor>
</mujoco>
