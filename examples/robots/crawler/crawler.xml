<!-- gnrel-crawler: a planar quadruped authored for gnrel (in no benchmark), the worked example
     of docs/robots.md. A capsule torso on a planar root (x slide, z slide, pitch hinge) with
     four two-link legs, each a hip and a knee hinge about the y axis driven by a motor: 8
     actuated joints. An IMU site on the torso carries a gyro, every foot a touch sensor. -->
<mujoco model="gnrel-crawler">
  <compiler angle="degree" inertiafromgeom="true"/>
  <option gravity="0 0 -9.81" timestep="0.01" integrator="RK4"/>
  <default>
    <joint armature="0.05" damping="0.5" limited="true" solimplimit="0 0.99 0.01"/>
    <geom conaffinity="0" condim="3" contype="1" friction="0.9 0.1 0.1" rgba="0.55 0.45 0.35 1" solimp="0.0 0.8 0.01" solref="0.02 1" density="500"/>
    <motor ctrllimited="true" ctrlrange="-1 1"/>
  </default>
  <worldbody>
    <light cutoff="100" diffuse="1 1 1" dir="0 0 -1.3" directional="true" exponent="1" pos="0 0 1.3" specular=".1 .1 .1"/>
    <geom conaffinity="1" condim="3" name="floor" pos="0 0 0" rgba="0.8 0.9 0.8 1" size="40 40 40" type="plane"/>
    <body name="torso" pos="0 0 0.42">
      <joint armature="0" axis="1 0 0" damping="0" limited="false" name="rootx" pos="0 0 0" stiffness="0" type="slide"/>
      <joint armature="0" axis="0 0 1" damping="0" limited="false" name="rootz" pos="0 0 0" stiffness="0" type="slide"/>
      <joint armature="0" axis="0 1 0" damping="0" limited="false" name="rooty" pos="0 0 0" stiffness="0" type="hinge"/>
      <geom fromto="-0.35 0 0 0.35 0 0" name="torso" size="0.06" type="capsule"/>
      <site name="imu" pos="0 0 0" size="0.02"/>
      <body name="fl_thigh" pos="0.3 0.12 0">
        <joint axis="0 1 0" name="fl_hip" pos="0 0 0" range="-60 60" type="hinge"/>
        <geom fromto="0 0 0 0 0 -0.2" name="fl_thigh" size="0.035" type="capsule"/>
        <body name="fl_shin" pos="0 0 -0.2">
          <joint axis="0 1 0" name="fl_knee" pos="0 0 0" range="-90 10" type="hinge"/>
          <geom fromto="0 0 0 0.05 0 -0.18" name="fl_shin" size="0.03" type="capsule"/>
          <site name="fl_foot" pos="0.05 0 -0.18" size="0.04"/>
        </body>
      </body>
      <body name="fr_thigh" pos="0.3 -0.12 0">
        <joint axis="0 1 0" name="fr_hip" pos="0 0 0" range="-60 60" type="hinge"/>
        <geom fromto="0 0 0 0 0 -0.2" name="fr_thigh" size="0.035" type="capsule"/>
        <body name="fr_shin" pos="0 0 -0.2">
          <joint axis="0 1 0" name="fr_knee" pos="0 0 0" range="-90 10" type="hinge"/>
          <geom fromto="0 0 0 0.05 0 -0.18" name="fr_shin" size="0.03" type="capsule"/>
          <site name="fr_foot" pos="0.05 0 -0.18" size="0.04"/>
        </body>
      </body>
      <body name="bl_thigh" pos="-0.3 0.12 0">
        <joint axis="0 1 0" name="bl_hip" pos="0 0 0" range="-60 60" type="hinge"/>
        <geom fromto="0 0 0 0 0 -0.2" name="bl_thigh" size="0.035" type="capsule"/>
        <body name="bl_shin" pos="0 0 -0.2">
          <joint axis="0 1 0" name="bl_knee" pos="0 0 0" range="-10 90" type="hinge"/>
          <geom fromto="0 0 0 -0.05 0 -0.18" name="bl_shin" size="0.03" type="capsule"/>
          <site name="bl_foot" pos="-0.05 0 -0.18" size="0.04"/>
        </body>
      </body>
      <body name="br_thigh" pos="-0.3 -0.12 0">
        <joint axis="0 1 0" name="br_hip" pos="0 0 0" range="-60 60" type="hinge"/>
        <geom fromto="0 0 0 0 0 -0.2" name="br_thigh" size="0.035" type="capsule"/>
        <body name="br_shin" pos="0 0 -0.2">
          <joint axis="0 1 0" name="br_knee" pos="0 0 0" range="-10 90" type="hinge"/>
          <geom fromto="0 0 0 -0.05 0 -0.18" name="br_shin" size="0.03" type="capsule"/>
          <site name="br_foot" pos="-0.05 0 -0.18" size="0.04"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor gear="40" joint="fl_hip" name="fl_hip"/>
    <motor gear="30" joint="fl_knee" name="fl_knee"/>
    <motor gear="40" joint="fr_hip" name="fr_hip"/>
    <motor gear="30" joint="fr_knee" name="fr_knee"/>
    <motor gear="40" joint="bl_hip" name="bl_hip"/>
    <motor gear="30" joint="bl_knee" name="bl_knee"/>
    <motor gear="40" joint="br_hip" name="br_hip"/>
    <motor gear="30" joint="br_knee" name="br_knee"/>
  </actuator>
  <sensor>
    <gyro name="torso_gyro" site="imu"/>
    <touch name="fl_touch" site="fl_foot"/>
    <touch name="fr_touch" site="fr_foot"/>
    <touch name="bl_touch" site="bl_foot"/>
    <touch name="br_touch" site="br_foot"/>
  </sensor>
</mujoco>
