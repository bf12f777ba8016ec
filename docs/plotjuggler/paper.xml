<?xml version='1.0' encoding='UTF-8'?>
<!-- PlotJuggler layout for a rac-controller MCAP recording (docs/recording.md, "PlotJuggler"):
     the paper's figures. Open the recording first (File, Open data file, all topics), then
     load this layout (File, Load layout). Curve names are the series PlotJuggler 3.17's MCAP
     loader gives JSON channels: topic, then /key per object member and [i] per array item. -->
<root>
 <tabbed_widget name="Main Window" parent="main_window">
  <Tab tab_name="tracking (Fig. 2, 3)" containers="1">
   <Container>
    <DockSplitter orientation="-" count="3" sizes="0.333333;0.333333;0.333333">
      <DockArea name="position error norm [m]">
       <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
        <limitY/>
        <curve name="/tracking/position_norm" color="#1f77b4"/>
       </plot>
      </DockArea>
      <DockArea name="orientation error angle [rad]">
       <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
        <limitY/>
        <curve name="/tracking/orientation_angle" color="#1f77b4"/>
       </plot>
      </DockArea>
      <DockArea name="position error [m]">
       <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
        <limitY/>
        <curve name="/tracking/position/x" color="#1f77b4"/>
        <curve name="/tracking/position/y" color="#ff7f0e"/>
        <curve name="/tracking/position/z" color="#2ca02c"/>
       </plot>
      </DockArea>
    </DockSplitter>
   </Container>
  </Tab>
  <Tab tab_name="joint positions" containers="1">
   <Container>
    <DockSplitter orientation="-" count="2" sizes="0.500000;0.500000">
      <DockArea name="q [rad]">
       <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
        <limitY/>
        <curve name="/joint_states/position[0]" color="#1f77b4"/>
        <curve name="/joint_states/position[1]" color="#ff7f0e"/>
        <curve name="/joint_states/position[2]" color="#2ca02c"/>
        <curve name="/joint_states/position[3]" color="#d62728"/>
        <curve name="/joint_states/position[4]" color="#9467bd"/>
        <curve name="/joint_states/position[5]" color="#8c564b"/>
        <curve name="/joint_states/position[6]" color="#e377c2"/>
       </plot>
      </DockArea>
      <DockArea name="q' [rad/s]">
       <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
        <limitY/>
        <curve name="/joint_states/velocity[0]" color="#1f77b4"/>
        <curve name="/joint_states/velocity[1]" color="#ff7f0e"/>
        <curve name="/joint_states/velocity[2]" color="#2ca02c"/>
        <curve name="/joint_states/velocity[3]" color="#d62728"/>
        <curve name="/joint_states/velocity[4]" color="#9467bd"/>
        <curve name="/joint_states/velocity[5]" color="#8c564b"/>
        <curve name="/joint_states/velocity[6]" color="#e377c2"/>
       </plot>
      </DockArea>
    </DockSplitter>
   </Container>
  </Tab>
  <Tab tab_name="torques" containers="1">
   <Container>
    <DockSplitter orientation="-" count="2" sizes="0.500000;0.500000">
      <DockArea name="tau [N m]">
       <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
        <limitY/>
        <curve name="/command/tau[0]" color="#1f77b4"/>
        <curve name="/command/tau[1]" color="#ff7f0e"/>
        <curve name="/command/tau[2]" color="#2ca02c"/>
        <curve name="/command/tau[3]" color="#d62728"/>
        <curve name="/command/tau[4]" color="#9467bd"/>
        <curve name="/command/tau[5]" color="#8c564b"/>
        <curve name="/command/tau[6]" color="#e377c2"/>
       </plot>
      </DockArea>
      <DockArea name="saturated joints (bit i: joint i clamped)">
       <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
        <limitY/>
        <curve name="/command/saturated" color="#1f77b4"/>
       </plot>
      </DockArea>
    </DockSplitter>
   </Container>
  </Tab>
  <Tab tab_name="loop timing" containers="1">
   <Container>
    <DockSplitter orientation="-" count="2" sizes="0.500000;0.500000">
      <DockArea name="wake-up lateness, compute [ns]">
       <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
        <limitY/>
        <curve name="/timing/wake_lateness_ns" color="#1f77b4"/>
        <curve name="/timing/compute_ns" color="#ff7f0e"/>
       </plot>
      </DockArea>
      <DockArea name="state age, state to torque [ns]">
       <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
        <limitY/>
        <curve name="/timing/state_age_ns" color="#1f77b4"/>
        <curve name="/timing/state_to_torque_ns" color="#ff7f0e"/>
       </plot>
      </DockArea>
    </DockSplitter>
   </Container>
  </Tab>
  <currentTabIndex index="0"/>
 </tabbed_widget>
 <use_relative_time_offset enabled="0"/>
</root>
