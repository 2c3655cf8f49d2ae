<!--
  An 18-DoF radial hexapod after Li, Wei & Qiu (Actuators 2023), Section 2.1.

  Body frame: x to the right, y forward (the paper's forward axis), z up.
  Legs are listed in ring order, counter-clockwise seen from above, starting
  at the right front leg; leg i stands at 60 * (i + 1) degrees from body +x.
  Every leg is hip (yaw about z), knee and ankle (pitch about -y of the leg,
  positive lifts the femur / swings the tibia outward). At zero angles the
  femur is horizontal and the tibia hangs straight down.

  Units: metres, kilograms, seconds, radians, newton-metres.
  Physics options (timestep, solver, cone) belong to the arena, not to this file.
-->
<mujoco model="hexapod">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="hexapod">
      <geom condim="3" friction="1 0.005 0.0001" contype="1" conaffinity="1"
            rgba="0.25 0.27 0.32 1"/>
      <joint type="hinge" damping="0.05" armature="0.005"/>
      <!-- Servo: proportional gain (N m / rad), damping gain (N m s / rad),
           stall torque (N m); the control range is the joint range. -->
      <position kp="30" kv="0.5" forcerange="-4 4" inheritrange="1"/>
      <site group="3" rgba="1 0.3 0.3 0.3"/>
      <default class="torso">
        <geom type="cylinder" size="0.085 0.02" mass="1.2" rgba="0.85 0.55 0.15 1"/>
      </default>
      <default class="coxa">
        <joint axis="0 0 1" range="-0.8 0.8"/>
        <geom type="capsule" fromto="0 0 0 0.04 0 0" size="0.012" mass="0.05"/>
      </default>
      <default class="femur">
        <joint axis="0 -1 0" range="-1.0 1.5"/>
        <geom type="capsule" fromto="0 0 0 0.08 0 0" size="0.01" mass="0.08"/>
      </default>
      <default class="tibia">
        <joint axis="0 -1 0" range="-1.2 1.2"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.17" size="0.008" mass="0.06"/>
      </default>
      <default class="foot">
        <geom type="sphere" size="0.012" mass="0.01" rgba="0.1 0.1 0.1 1"/>
        <!-- Slightly larger than the foot so the touch sensor sees every contact. -->
        <site type="sphere" size="0.014"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="torso" childclass="hexapod">
      <camera name="egocentric" pos="0 0.09 0.03" xyaxes="1 0 0 0 0 1" fovy="80"/>
      <camera name="tracking" mode="trackcom" pos="0 -0.9 0.6" xyaxes="1 0 0 0 0.6 0.8"/>
      <camera name="side" mode="trackcom" pos="1.0 0 0.4" xyaxes="0 1 0 -0.35 0 0.94"/>
      <geom name="torso" class="torso"/>
      <site name="imu" pos="0 0 0" size="0.01"/>
      <body name="right_front_coxa" childclass="coxa" pos="0.045 0.077942286 0" euler="0 0 1.047197551">
        <joint name="right_front_hip"/>
        <geom name="right_front_coxa"/>
        <body name="right_front_femur" childclass="femur" pos="0.04 0 0">
          <joint name="right_front_knee"/>
          <geom name="right_front_femur"/>
          <body name="right_front_tibia" childclass="tibia" pos="0.08 0 0">
            <joint name="right_front_ankle"/>
            <geom name="right_front_tibia"/>
            <body name="right_front_foot" childclass="foot" pos="0 0 -0.17">
              <geom name="right_front_foot"/>
              <site name="right_front_foot_touch"/>
            </body>
          </body>
        </body>
      </body>
      <body name="left_front_coxa" childclass="coxa" pos="-0.045 0.077942286 0" euler="0 0 2.094395102">
        <joint name="left_front_hip"/>
        <geom name="left_front_coxa"/>
        <body name="left_front_femur" childclass="femur" pos="0.04 0 0">
          <joint name="left_front_knee"/>
          <geom name="left_front_femur"/>
          <body name="left_front_tibia" childclass="tibia" pos="0.08 0 0">
            <joint name="left_front_ankle"/>
            <geom name="left_front_tibia"/>
            <body name="left_front_foot" childclass="foot" pos="0 0 -0.17">
              <geom name="left_front_foot"/>
              <site name="left_front_foot_touch"/>
            </body>
          </body>
        </body>
      </body>
      <body name="left_middle_coxa" childclass="coxa" pos="-0.09 0 0" euler="0 0 3.141592654">
        <joint name="left_middle_hip"/>
        <geom name="left_middle_coxa"/>
        <body name="left_middle_femur" childclass="femur" pos="0.04 0 0">
          <joint name="left_middle_knee"/>
          <geom name="left_middle_femur"/>
          <body name="left_middle_tibia" childclass="tibia" pos="0.08 0 0">
            <joint name="left_middle_ankle"/>
            <geom name="left_middle_tibia"/>
            <body name="left_middle_foot" childclass="foot" pos="0 0 -0.17">
              <geom name="left_middle_foot"/>
              <site name="left_middle_foot_touch"/>
            </body>
          </body>
        </body>
      </body>
      <body name="left_rear_coxa" childclass="coxa" pos="-0.045 -0.077942286 0" euler="0 0 4.188790205">
        <joint name="left_rear_hip"/>
        <geom name="left_rear_coxa"/>
        <body name="left_rear_femur" childclass="femur" pos="0.04 0 0">
          <joint name="left_rear_knee"/>
          <geom name="left_rear_femur"/>
          <body name="left_rear_tibia" childclass="tibia" pos="0.08 0 0">
            <joint name="left_rear_ankle"/>
            <geom name="left_rear_tibia"/>
            <body name="left_rear_foot" childclass="foot" pos="0 0 -0.17">
              <geom name="left_rear_foot"/>
              <site name="left_rear_foot_touch"/>
            </body>
          </body>
        </body>
      </body>
      <body name="right_rear_coxa" childclass="coxa" pos="0.045 -0.077942286 0" euler="0 0 5.235987756">
        <joint name="right_rear_hip"/>
        <geom name="right_rear_coxa"/>
        <body name="right_rear_femur" childclass="femur" pos="0.04 0 0">
          <joint name="right_rear_knee"/>
          <geom name="right_rear_femur"/>
          <body name="right_rear_tibia" childclass="tibia" pos="0.08 0 0">
            <joint name="right_rear_ankle"/>
            <geom name="right_rear_tibia"/>
            <body name="right_rear_foot" childclass="foot" pos="0 0 -0.17">
              <geom name="right_rear_foot"/>
              <site name="right_rear_foot_touch"/>
            </body>
          </body>
        </body>
      </body>
      <body name="right_middle_coxa" childclass="coxa" pos="0.09 0 0" euler="0 0 0">
        <joint name="right_middle_hip"/>
        <geom name="right_middle_coxa"/>
        <body name="right_middle_femur" childclass="femur" pos="0.04 0 0">
          <joint name="right_middle_knee"/>
          <geom name="right_middle_femur"/>
          <body name="right_middle_tibia" childclass="tibia" pos="0.08 0 0">
            <joint name="right_middle_ankle"/>
            <geom name="right_middle_tibia"/>
            <body name="right_middle_foot" childclass="foot" pos="0 0 -0.17">
              <geom name="right_middle_foot"/>
              <site name="right_middle_foot_touch"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <position name="right_front_hip" class="coxa" joint="right_front_hip"/>
    <position name="right_front_knee" class="femur" joint="right_front_knee"/>
    <position name="right_front_ankle" class="tibia" joint="right_front_ankle"/>
    <position name="left_front_hip" class="coxa" joint="left_front_hip"/>
    <position name="left_front_knee" class="femur" joint="left_front_knee"/>
    <position name="left_front_ankle" class="tibia" joint="left_front_ankle"/>
    <position name="left_middle_hip" class="coxa" joint="left_middle_hip"/>
    <position name="left_middle_knee" class="femur" joint="left_middle_knee"/>
    <position name="left_middle_ankle" class="tibia" joint="left_middle_ankle"/>
    <position name="left_rear_hip" class="coxa" joint="left_rear_hip"/>
    <position name="left_rear_knee" class="femur" joint="left_rear_knee"/>
    <position name="left_rear_ankle" class="tibia" joint="left_rear_ankle"/>
    <position name="right_rear_hip" class="coxa" joint="right_rear_hip"/>
    <position name="right_rear_knee" class="femur" joint="right_rear_knee"/>
    <position name="right_rear_ankle" class="tibia" joint="right_rear_ankle"/>
    <position name="right_middle_hip" class="coxa" joint="right_middle_hip"/>
    <position name="right_middle_knee" class="femur" joint="right_middle_knee"/>
    <position name="right_middle_ankle" class="tibia" joint="right_middle_ankle"/>
  </actuator>

  <!-- No actuatorfrc sensors: MuJoCo computes them in the acceleration stage,
       which after a step describes the last substep's start. The joint torques
       are the servo law at the observed state (observations.servo_torques). -->
  <sensor>
    <framequat name="torso_quat" objtype="site" objname="imu"/>
    <gyro name="torso_gyro" site="imu"/>
    <velocimeter name="torso_velocimeter" site="imu"/>
    <accelerometer name="torso_accelerometer" site="imu"/>
    <framelinvel name="torso_world_linvel" objtype="site" objname="imu"/>
    <touch name="right_front_foot_touch" site="right_front_foot_touch"/>
    <touch name="left_front_foot_touch" site="left_front_foot_touch"/>
    <touch name="left_middle_foot_touch" site="left_middle_foot_touch"/>
    <touch name="left_rear_foot_touch" site="left_rear_foot_touch"/>
    <touch name="right_rear_foot_touch" site="right_rear_foot_touch"/>
    <touch name="right_middle_foot_touch" site="right_middle_foot_touch"/>
    <jointvel name="right_front_hip_velocity" joint="right_front_hip"/>
    <jointvel name="right_front_knee_velocity" joint="right_front_knee"/>
    <jointvel name="right_front_ankle_velocity" joint="right_front_ankle"/>
    <jointvel name="left_front_hip_velocity" joint="left_front_hip"/>
    <jointvel name="left_front_knee_velocity" joint="left_front_knee"/>
    <jointvel name="left_front_ankle_velocity" joint="left_front_ankle"/>
    <jointvel name="left_middle_hip_velocity" joint="left_middle_hip"/>
    <jointvel name="left_middle_knee_velocity" joint="left_middle_knee"/>
    <jointvel name="left_middle_ankle_velocity" joint="left_middle_ankle"/>
    <jointvel name="left_rear_hip_velocity" joint="left_rear_hip"/>
    <jointvel name="left_rear_knee_velocity" joint="left_rear_knee"/>
    <jointvel name="left_rear_ankle_velocity" joint="left_rear_ankle"/>
    <jointvel name="right_rear_hip_velocity" joint="right_rear_hip"/>
    <jointvel name="right_rear_knee_velocity" joint="right_rear_knee"/>
    <jointvel name="right_rear_ankle_velocity" joint="right_rear_ankle"/>
    <jointvel name="right_middle_hip_velocity" joint="right_middle_hip"/>
    <jointvel name="right_middle_knee_velocity" joint="right_middle_knee"/>
    <jointvel name="right_middle_ankle_velocity" joint="right_middle_ankle"/>
    <!-- Contacts between two of the robot's own geoms (Section 3.3's
         self-collision); parent-child pairs are filtered out by MuJoCo. -->
    <contact name="self_contact" subtree1="torso" subtree2="torso" data="found" num="1"/>
  </sensor>
</mujoco>
