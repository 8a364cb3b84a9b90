<!--
  The assembly scene: the xArm-7 with its gripper on a table, four colored blocks with magnetic
  connectors at their ends, and a heavy object (a stack of paper reams) to push.

  Task Description: pick the black block, mate it with the blue one (connectors latch), push the
    heavy object with the assembly.
  Randomizations (bt_assembly.sim.world.AssemblyWorld.reset): block positions and yaws, the
    friction of pads, table and heavy object, the heavy object's mass, contact parameters.
  Success Conditions: black and blue latched, heavy object moved by the push distance.

  Frames: world = robot base frame; x forward, y left, z up; the table top is z = 0.
  Names the world relies on: blocks <color> with geoms <color>_block and connector sites
  <color>_conn_a (+x end) / <color>_conn_b (-x end, x axis out of the face); welds
  magnet_<a>_<b>; pairs <pad>_<color>, table_<color>, heavy_<color>, heavy_table; cameras
  overview and (from xarm7.xml) wrist_cam.
-->
<mujoco model="assembly">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="50"/>
  <visual>
    <global offwidth="1280" offheight="960"/>
    <quality shadowsize="2048"/>
    <headlight ambient="0.25 0.25 0.25" diffuse="0.25 0.25 0.25" specular="0 0 0"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" width="256" height="256"
             rgb1="0.78 0.74 0.66" rgb2="0.74 0.70 0.62"/>
    <material name="table" texture="grid" texrepeat="6 6" rgba="1 1 1 1" specular="0" shininess="0"/>
    <material name="floor" rgba="0.35 0.37 0.40 1"/>
    <material name="paper" rgba="0.95 0.95 0.92 1"/>
    <material name="black" rgba="0.08 0.08 0.09 1" specular="0.3" shininess="0.4"/>
    <material name="blue" rgba="0.10 0.30 0.85 1" specular="0.3" shininess="0.4"/>
    <material name="red" rgba="0.85 0.15 0.12 1" specular="0.3" shininess="0.4"/>
    <material name="green" rgba="0.15 0.65 0.25 1" specular="0.3" shininess="0.4"/>
  </asset>

  <default>
    <default class="block">
      <!-- 3-D printed PLA block, 0.15 x 0.04 x 0.04 m, about 0.1 kg -->
      <geom type="box" size="0.075 0.02 0.02" mass="0.1" solref="0.02 1"/>
    </default>
    <default class="connector">
      <!-- a thin plate on the end face; the site frame's x axis points out of the face -->
      <site type="box" size="0.0008 0.008 0.008" rgba="0.75 0.75 0.75 1"/>
    </default>
  </default>

  <include file="xarm7.xml"/>

  <worldbody>
    <light name="key" pos="0.6 -0.6 1.6" dir="-0.2 0.4 -1" diffuse="0.45 0.45 0.45" specular="0.1 0.1 0.1"
           castshadow="true"/>
    <light name="fill" pos="-0.4 0.6 1.4" dir="0.4 -0.4 -1" diffuse="0.2 0.2 0.2" specular="0 0 0"
           castshadow="false"/>
    <geom name="floor" type="plane" size="3 3 0.1" pos="0 0 -0.75" material="floor"
          contype="0" conaffinity="0"/>
    <geom name="table" type="box" size="0.65 0.6 0.02" pos="0.35 0 -0.02" material="table"/>
    <camera name="overview" pos="1.25 -0.75 0.75" xyaxes="0.52 0.85 0 -0.33 0.2 0.92"
            fovy="45"/>

    <body name="black" pos="0.4 -0.1 0.0201">
      <freejoint name="black_free"/>
      <geom name="black_block" class="block" material="black"/>
      <site name="black_conn_a" class="connector" pos="0.075 0 0"/>
      <site name="black_conn_b" class="connector" pos="-0.075 0 0" euler="0 0 3.14159265358979"/>
    </body>
    <body name="blue" pos="0.4 0.05 0.0201">
      <freejoint name="blue_free"/>
      <geom name="blue_block" class="block" material="blue"/>
      <site name="blue_conn_a" class="connector" pos="0.075 0 0"/>
      <site name="blue_conn_b" class="connector" pos="-0.075 0 0" euler="0 0 3.14159265358979"/>
    </body>
    <body name="red" pos="0.52 -0.12 0.0201">
      <freejoint name="red_free"/>
      <geom name="red_block" class="block" material="red"/>
      <site name="red_conn_a" class="connector" pos="0.075 0 0"/>
      <site name="red_conn_b" class="connector" pos="-0.075 0 0" euler="0 0 3.14159265358979"/>
    </body>
    <body name="green" pos="0.52 0.08 0.0201">
      <freejoint name="green_free"/>
      <geom name="green_block" class="block" material="green"/>
      <site name="green_conn_a" class="connector" pos="0.075 0 0"/>
      <site name="green_conn_b" class="connector" pos="-0.075 0 0" euler="0 0 3.14159265358979"/>
    </body>

    <!-- A stack of paper reams: 0.297 x 0.21 x 0.10 m, mass set by the world (3 kg default). -->
    <body name="heavy" pos="0.45 0.33 0.0501">
      <freejoint name="heavy_free"/>
      <geom name="heavy_box" type="box" size="0.1485 0.105 0.05" mass="3.0" material="paper"/>
    </body>
  </worldbody>

  <equality>
    <weld name="magnet_black_blue" body1="black" body2="blue" active="false" solref="0.01 1"/>
    <weld name="magnet_black_red" body1="black" body2="red" active="false" solref="0.01 1"/>
    <weld name="magnet_black_green" body1="black" body2="green" active="false" solref="0.01 1"/>
    <weld name="magnet_blue_red" body1="blue" body2="red" active="false" solref="0.01 1"/>
    <weld name="magnet_blue_green" body1="blue" body2="green" active="false" solref="0.01 1"/>
    <weld name="magnet_red_green" body1="red" body2="green" active="false" solref="0.01 1"/>
  </equality>

  <contact>
    <pair name="left_pad_black" geom1="left_pad" geom2="black_block" condim="4" friction="0.6 0.6 0.005 0.0001 0.0001"/>
    <pair name="left_pad_blue" geom1="left_pad" geom2="blue_block" condim="4" friction="0.6 0.6 0.005 0.0001 0.0001"/>
    <pair name="left_pad_red" geom1="left_pad" geom2="red_block" condim="4" friction="0.6 0.6 0.005 0.0001 0.0001"/>
    <pair name="left_pad_green" geom1="left_pad" geom2="green_block" condim="4" friction="0.6 0.6 0.005 0.0001 0.0001"/>
    <pair name="right_pad_black" geom1="right_pad" geom2="black_block" condim="4" friction="0.6 0.6 0.005 0.0001 0.0001"/>
    <pair name="right_pad_blue" geom1="right_pad" geom2="blue_block" condim="4" friction="0.6 0.6 0.005 0.0001 0.0001"/>
    <pair name="right_pad_red" geom1="right_pad" geom2="red_block" condim="4" friction="0.6 0.6 0.005 0.0001 0.0001"/>
    <pair name="right_pad_green" geom1="right_pad" geom2="green_block" condim="4" friction="0.6 0.6 0.005 0.0001 0.0001"/>
    <pair name="table_black" geom1="table" geom2="black_block" friction="0.4 0.4 0.005 0.0001 0.0001"/>
    <pair name="heavy_black" geom1="heavy_box" geom2="black_block" friction="0.4 0.4 0.005 0.0001 0.0001"/>
    <pair name="table_blue" geom1="table" geom2="blue_block" friction="0.4 0.4 0.005 0.0001 0.0001"/>
    <pair name="heavy_blue" geom1="heavy_box" geom2="blue_block" friction="0.4 0.4 0.005 0.0001 0.0001"/>
    <pair name="table_red" geom1="table" geom2="red_block" friction="0.4 0.4 0.005 0.0001 0.0001"/>
    <pair name="heavy_red" geom1="heavy_box" geom2="red_block" friction="0.4 0.4 0.005 0.0001 0.0001"/>
    <pair name="table_green" geom1="table" geom2="green_block" friction="0.4 0.4 0.005 0.0001 0.0001"/>
    <pair name="heavy_green" geom1="heavy_box" geom2="green_block" friction="0.4 0.4 0.005 0.0001 0.0001"/>
    <pair name="heavy_table" geom1="table" geom2="heavy_box" condim="3"
          friction="0.3 0.3 0.005 0.0001 0.0001"/>
  </contact>
</mujoco>
