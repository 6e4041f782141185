<!--
  Franka Emika Panda, 7-DoF arm + hand, written for swqp.

  Source of every number: franka_ros' panda description as shipped by
  example-robot-data 6.0.0 (Apache-2.0):
    robots/panda_description/urdf/panda.urdf            kinematics, limits, inertials
    robots/panda_description/urdf/panda_collision.urdf  cylinder + two spheres per link

  Conventions
  - Bodies carry the URDF link names (panda_link0 ... panda_link7, panda_hand,
    panda_leftfinger, panda_rightfinger); joints the URDF joint names. A body
    frame equals the URDF link frame.
  - Fixed URDF joints are folded into body poses: panda_link8 (0.107 m along
    link7 z) and panda_hand_joint (-pi/4 about z) give the panda_hand pose.
  - Angles are radians and euler="r p y" with eulerseq="XYZ" (fixed axes),
    which is exactly URDF's rpy.
  - The fingers have no joints (the controller is 7-DoF): they are fixed
    bodies at the URDF prismatic joints' q = 0.04 m each (gripper fully open,
    0.08 m between the fingers), i.e. at (0, +-0.04, 0.0584) in the hand frame.
  - Site "tcp" on panda_hand = URDF link panda_hand_tcp (0.1034 m along hand z):
    the end-effector point.
  - Collision geometry (group 3): each URDF cylinder + two end spheres is
    exactly a capsule, written fromto between the two sphere centres; names are
    the link name, "_b" for a link's second capsule. contype = conaffinity = 0:
    the arm never collides in simulation (obstacles are visual-only); the
    controller reads these geoms as its collision capsules.
  - Visual geometry (group 2) is a simplified, slightly thinner copy, no collision.
  - Actuators: torque motors, ctrlrange = Franka effort limits, N m.
-->
<mujoco model="panda">
  <compiler angle="radian" eulerseq="XYZ" autolimits="true"/>
  <option timestep="0.001" integrator="implicitfast" gravity="0 0 -9.81"/>

  <default>
    <default class="panda">
      <!-- Small viscous damping (N m s/rad) and rotor inertia (kg m^2): they keep the
           light wrist links well conditioned at the 1 ms step. -->
      <joint axis="0 0 1" damping="1.0" armature="0.1"/>
      <site group="4" size="0.005" rgba="1 0 0 1"/>
      <default class="visual">
        <geom group="2" contype="0" conaffinity="0" type="capsule" rgba="0.95 0.95 0.95 1"/>
        <default class="visual_dark">
          <geom rgba="0.25 0.25 0.25 1"/>
        </default>
      </default>
      <default class="collision">
        <geom group="3" contype="0" conaffinity="0" type="capsule" rgba="0.9 0.3 0.2 0.4"/>
      </default>
    </default>
  </default>

  <worldbody>
    <light name="top" pos="0 0 3" dir="0 0 -1" directional="true"/>

    <body name="panda_link0" childclass="panda">
      <inertial pos="-0.041018 -0.00014 0.049974" mass="0.629769"
                fullinertia="0.00315 0.00388 0.004285 8.2904e-07 0.00015 8.2299e-06"/>
      <geom name="panda_link0" class="collision" fromto="-0.06 0 0.06 -0.09 0 0.06" size="0.09"/>
      <geom class="visual" fromto="-0.06 0 0.06 -0.09 0 0.06" size="0.085"/>
      <geom class="visual" type="cylinder" fromto="0 0 0 0 0 0.14" size="0.07"/>

      <body name="panda_link1" pos="0 0 0.333">
        <inertial pos="0.003875 0.002081 -0.04762" mass="4.970684"
                  fullinertia="0.70337 0.70661 0.009117 -0.000139 0.006772 0.019169"/>
        <joint name="panda_joint1" range="-2.8973 2.8973"/>
        <geom name="panda_link1" class="collision" fromto="0 0 -0.05 0 0 -0.333" size="0.09"/>
        <geom class="visual" fromto="0 0 -0.05 0 0 -0.19" size="0.085"/>

        <body name="panda_link2" euler="-1.5707963267948966 0 0">
          <inertial pos="-0.003141 -0.02872 0.003495" mass="0.646926"
                    fullinertia="0.007962 0.02811 0.025995 -0.003925 0.010254 0.000704"/>
          <joint name="panda_joint2" range="-1.7628 1.7628"/>
          <geom name="panda_link2" class="collision" fromto="0 0 0.06 0 0 -0.06" size="0.09"/>
          <geom class="visual" fromto="0 0 0.06 0 0 -0.06" size="0.085"/>
          <geom class="visual" fromto="0 0 0 0 -0.2 0" size="0.07"/>

          <body name="panda_link3" pos="0 -0.316 0" euler="1.5707963267948966 0 0">
            <inertial pos="0.027518 0.039252 -0.066502" mass="3.228604"
                      fullinertia="0.037242 0.036155 0.01083 -0.004761 -0.011396 -0.012805"/>
            <joint name="panda_joint3" range="-2.8973 2.8973"/>
            <geom name="panda_link3" class="collision" fromto="0 0 -0.07 0 0 -0.22" size="0.09"/>
            <geom class="visual" fromto="0 0 -0.07 0 0 -0.22" size="0.085"/>
            <geom class="visual" fromto="0 0 0 0.0825 0 0" size="0.07"/>

            <body name="panda_link4" pos="0.0825 0 0" euler="1.5707963267948966 0 0">
              <inertial pos="-0.05317 0.104419 0.027454" mass="3.587895"
                        fullinertia="0.025853 0.019552 0.028323 0.007796 -0.001332 0.008641"/>
              <joint name="panda_joint4" range="-3.0718 -0.0698"/>
              <geom name="panda_link4" class="collision" fromto="0 0 0.06 0 0 -0.06" size="0.09"/>
              <geom class="visual" fromto="0 0 0.06 0 0 -0.06" size="0.085"/>
              <geom class="visual" fromto="0 0 0 -0.0825 0.2 0" size="0.07"/>

              <body name="panda_link5" pos="-0.0825 0.384 0" euler="-1.5707963267948966 0 0">
                <inertial pos="-0.011953 0.041065 -0.038437" mass="1.225946"
                          fullinertia="0.035549 0.029474 0.008627 -0.002117 -0.004037 0.000229"/>
                <joint name="panda_joint5" range="-2.8973 2.8973"/>
                <geom name="panda_link5" class="collision" fromto="0 0 -0.21 0 0 -0.31" size="0.09"/>
                <geom name="panda_link5_b" class="collision" fromto="0 0.08 -0.06 0 0.08 -0.2"
                      size="0.055"/>
                <geom class="visual" fromto="0 0 -0.21 0 0 -0.31" size="0.085"/>
                <geom class="visual" fromto="0 0.08 -0.06 0 0.08 -0.2" size="0.05"/>

                <body name="panda_link6" euler="1.5707963267948966 0 0">
                  <inertial pos="0.060149 -0.014117 -0.010517" mass="1.666555"
                            fullinertia="0.001964 0.004354 0.005433 0.000109 -0.001158 0.000341"/>
                  <joint name="panda_joint6" range="-0.0175 3.7525"/>
                  <geom name="panda_link6" class="collision" fromto="0 0 0.01 0 0 -0.07" size="0.08"/>
                  <geom class="visual" fromto="0 0 0.01 0 0 -0.07" size="0.075"/>
                  <geom class="visual" fromto="0 0 0 0.088 0 0" size="0.06"/>

                  <body name="panda_link7" pos="0.088 0 0" euler="1.5707963267948966 0 0">
                    <inertial pos="0.010517 -0.004252 0.061597" mass="0.735522"
                              fullinertia="0.012516 0.010027 0.004815 -0.000428 -0.001196 -0.000741"/>
                    <joint name="panda_joint7" range="-2.8973 2.8973"/>
                    <geom name="panda_link7" class="collision" fromto="0 0 0.08 0 0 -0.06" size="0.07"/>
                    <geom name="panda_link7_b" class="collision"
                          fromto="0.043535534 0.043535534 0.09 0.036464466 0.036464466 0.09"
                          size="0.045"/>
                    <geom class="visual_dark" fromto="0 0 0.08 0 0 -0.06" size="0.065"/>
                    <geom class="visual_dark"
                          fromto="0.043535534 0.043535534 0.09 0.036464466 0.036464466 0.09"
                          size="0.04"/>

                    <!-- panda_joint8 (0.107 m along z) + panda_hand_joint (-pi/4 about z) -->
                    <body name="panda_hand" pos="0 0 0.107" euler="0 0 -0.7853981633974483">
                      <inertial pos="-0.01 0 0.03" mass="0.73" fullinertia="0.001 0.0025 0.0017 0 0 0"/>
                      <geom name="panda_hand" class="collision" fromto="0 -0.075 0.03 0 0.075 0.03"
                            size="0.05"/>
                      <geom class="visual" fromto="0 -0.075 0.03 0 0.075 0.03" size="0.045"/>
                      <site name="tcp" pos="0 0 0.1034"/>

                      <!-- URDF panda_finger_joint1 (axis +y) at q = 0.04 m -->
                      <body name="panda_leftfinger" pos="0 0.04 0.0584">
                        <inertial pos="0 0 0" mass="0.015"
                                  fullinertia="2.375e-06 2.375e-06 7.5e-07 0 0 0"/>
                        <geom name="panda_leftfinger" class="collision"
                              fromto="0 0.015 0.015 0 0.015 0.045" size="0.015"/>
                        <geom class="visual_dark" fromto="0 0.015 0.015 0 0.015 0.045" size="0.012"/>
                      </body>

                      <!-- URDF panda_finger_joint2 (axis -y) at q = 0.04 m -->
                      <body name="panda_rightfinger" pos="0 -0.04 0.0584">
                        <inertial pos="0 0 0" mass="0.015"
                                  fullinertia="2.375e-06 2.375e-06 7.5e-07 0 0 0"/>
                        <geom name="panda_rightfinger" class="collision"
                              fromto="0 -0.015 0.015 0 -0.015 0.045" size="0.015"/>
                        <geom class="visual_dark" fromto="0 -0.015 0.015 0 -0.015 0.045"
                              size="0.012"/>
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

  <actuator>
    <!-- Franka effort limits, N m (panda.urdf <limit effort>) -->
    <motor name="panda_joint1" joint="panda_joint1" ctrlrange="-87 87"/>
    <motor name="panda_joint2" joint="panda_joint2" ctrlrange="-87 87"/>
    <motor name="panda_joint3" joint="panda_joint3" ctrlrange="-87 87"/>
    <motor name="panda_joint4" joint="panda_joint4" ctrlrange="-87 87"/>
    <motor name="panda_joint5" joint="panda_joint5" ctrlrange="-12 12"/>
    <motor name="panda_joint6" joint="panda_joint6" ctrlrange="-12 12"/>
    <motor name="panda_joint7" joint="panda_joint7" ctrlrange="-12 12"/>
  </actuator>

  <keyframe>
    <key name="home" qpos="0 -0.785 0 -2.356 0 1.571 0.785" ctrl="0 0 0 0 0 0 0"/>
  </keyframe>
</mujoco>
