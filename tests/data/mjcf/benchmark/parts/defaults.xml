<mujoco>
  <default>
    <geom friction="0.6 0.005 0.0001" condim="3"/>
    <default class="object">
      <geom density="500" material="cardboard"/>
      <default class="can">
        <!-- cans get priority: their own friction governs their contacts -->
        <geom type="cylinder" size="0.03 0.06" material="tin" friction="0.4 0.005 0.0001"
              priority="1"/>
      </default>
      <default class="crate">
        <geom type="box" size="0.03 0.04 0.05"/>
      </default>
    </default>
    <default class="shelf">
      <geom type="box" material="oak" friction="0.8 0.005 0.0001"/>
    </default>
    <default class="arm">
      <joint damping="5" armature="0.1" range="-160 160"/>
      <geom type="capsule" size="0.045" rgba="0.9 0.9 0.9 1"/>
      <default class="finger">
        <joint type="slide" axis="0 1 0" range="0 0.04" damping="1"/>
        <geom type="box" size="0.01 0.01 0.025" rgba="0.2 0.2 0.2 1"/>
      </default>
    </default>
    <default class="visual">
      <geom contype="0" conaffinity="0" group="2"/>
    </default>
  </default>
</mujoco>
