<?xml version="1.0"?>
<!--
  UltraSwarm XCell-60-class single-rotor helicopter: the second, much less stable airframe.

  Figures: Gavrilets' X-Cell 60 SE (mass, inertia, rotor radius and speed, hub height, tail arm,
  hub stiffness); the rest are estimates, listed in README.md beside this file with the
  equations and sign conventions. Same actuator channels as the coax:
    fcs/motor-upper-cmd  main rotor collective 0..1 (thrust),
    fcs/motor-lower-cmd  tail rotor collective 0..1, 0.5 = zero tail thrust; raising it yaws
                         the nose right (positive r), as raising the coax's lower rotor does,
    fcs/servo-roll-cmd, fcs/servo-pitch-cmd  cyclic, -1..1 of 8 deg, positive = positive
                         rolling / pitching moment (FRD),
    fcs/armed            0 spools the governed rotor down.
  Structural frame: metres, X aft, Y right, Z up, origin at the centre of the skids' bottom.
-->
<fdm_config name="xcell" version="2.0" release="ALPHA">
  <fileheader>
    <author>UltraSwarm</author>
    <description>XCell-60-class single main rotor and tail rotor helicopter</description>
  </fileheader>

  <metrics>
    <wingarea unit="M2">1.887</wingarea>
    <wingspan unit="M">1.55</wingspan>
    <chord unit="M">1.2</chord>
    <htailarea unit="M2">0</htailarea>
    <htailarm unit="M">0</htailarm>
    <vtailarea unit="M2">0</vtailarea>
    <vtailarm unit="M">0</vtailarm>
    <location name="AERORP" unit="M"><x>0</x><y>0</y><z>0.25</z></location>
    <location name="EYEPOINT" unit="M"><x>0</x><y>0</y><z>0.25</z></location>
    <location name="VRP" unit="M"><x>0</x><y>0</y><z>0.25</z></location>
  </metrics>

  <mass_balance>
    <ixx unit="KG*M2">0.18</ixx>
    <iyy unit="KG*M2">0.34</iyy>
    <izz unit="KG*M2">0.28</izz>
    <ixy unit="KG*M2">0</ixy>
    <ixz unit="KG*M2">0</ixz>
    <iyz unit="KG*M2">0</iyz>
    <emptywt unit="KG">8.2</emptywt>
    <!-- CG 0.25 m above the skids (estimate). -->
    <location name="CG" unit="M"><x>0</x><y>0</y><z>0.25</z></location>
    <pointmass name="payload">
      <weight unit="KG">0</weight>
      <location unit="M"><x>0</x><y>0</y><z>0.25</z></location>
    </pointmass>
  </mass_balance>

  <ground_reactions>
    <!-- Skids: k = 5125 N/m, c = 205 N*s/m per contact; four contacts carry 8.2 kg at a heave
         natural frequency sqrt(4k/m) = 50 rad/s (8 Hz), damping ratio 1, static deflection
         3.9 mm, the same dynamics as the coax's skids. -->
    <contact type="STRUCTURE" name="skid_front_left">
      <location unit="M"><x>-0.20</x><y>-0.18</y><z>0</z></location>
      <static_friction>0.8</static_friction><dynamic_friction>0.5</dynamic_friction>
      <spring_coeff unit="N/M">5125</spring_coeff><damping_coeff unit="N/M/SEC">205</damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="skid_front_right">
      <location unit="M"><x>-0.20</x><y>0.18</y><z>0</z></location>
      <static_friction>0.8</static_friction><dynamic_friction>0.5</dynamic_friction>
      <spring_coeff unit="N/M">5125</spring_coeff><damping_coeff unit="N/M/SEC">205</damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="skid_aft_left">
      <location unit="M"><x>0.20</x><y>-0.18</y><z>0</z></location>
      <static_friction>0.8</static_friction><dynamic_friction>0.5</dynamic_friction>
      <spring_coeff unit="N/M">5125</spring_coeff><damping_coeff unit="N/M/SEC">205</damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="skid_aft_right">
      <location unit="M"><x>0.20</x><y>0.18</y><z>0</z></location>
      <static_friction>0.8</static_friction><dynamic_friction>0.5</dynamic_friction>
      <spring_coeff unit="N/M">5125</spring_coeff><damping_coeff unit="N/M/SEC">205</damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="tail_end">
      <location unit="M"><x>1.05</x><y>0</y><z>0.30</z></location>
      <static_friction>0.8</static_friction><dynamic_friction>0.5</dynamic_friction>
      <spring_coeff unit="N/M">5125</spring_coeff><damping_coeff unit="N/M/SEC">205</damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="nose">
      <location unit="M"><x>-0.45</x><y>0</y><z>0.25</z></location>
      <static_friction>0.8</static_friction><dynamic_friction>0.5</dynamic_friction>
      <spring_coeff unit="N/M">5125</spring_coeff><damping_coeff unit="N/M/SEC">205</damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="rotor_head">
      <location unit="M"><x>0</x><y>0</y><z>0.52</z></location>
      <static_friction>0.8</static_friction><dynamic_friction>0.5</dynamic_friction>
      <spring_coeff unit="N/M">5125</spring_coeff><damping_coeff unit="N/M/SEC">205</damping_coeff>
    </contact>
  </ground_reactions>

  <system name="xcell-rotors">
    <property value="0">fcs/motor-upper-cmd</property>
    <property value="0">fcs/motor-lower-cmd</property>
    <property value="0">fcs/servo-roll-cmd</property>
    <property value="0">fcs/servo-pitch-cmd</property>
    <property value="0">fcs/armed</property>
    <!-- Variation (sitl/variation.py): motor-scale-upper = governed rotor speed, motor-scale-lower
         and thrust-scale-lower = tail rotor effectiveness, thrust-scale-upper = collective
         effectiveness, torque-scale-upper = main rotor torque; torque-scale-lower unused. -->
    <property value="1">fcs/var/motor-scale-upper</property>
    <property value="1">fcs/var/motor-scale-lower</property>
    <property value="1">fcs/var/thrust-scale-upper</property>
    <property value="1">fcs/var/thrust-scale-lower</property>
    <property value="1">fcs/var/torque-scale-upper</property>
    <property value="1">fcs/var/torque-scale-lower</property>
    <property value="0">fcs/var/servo-roll-offset</property>
    <property value="0">fcs/var/servo-pitch-offset</property>

    <channel name="rotor speed">
      <!-- Governed main rotor: 167 rad/s when armed, spooling with a 0.4 s lag. -->
      <fcs_function name="fcs/rotor/omega-target-radps">
        <function><product>
          <value>167</value><property>fcs/var/motor-scale-upper</property><property>fcs/armed</property>
        </product></function>
      </fcs_function>
      <lag_filter name="fcs/rotor/upper-omega-radps">
        <input>fcs/rotor/omega-target-radps</input><c1>2.5</c1>
      </lag_filter>
      <!-- Tail rotor geared 4.66:1 to the main rotor. -->
      <fcs_function name="fcs/rotor/lower-omega-radps">
        <function><product><value>4.66</value><property>fcs/rotor/upper-omega-radps</property></product></function>
      </fcs_function>
      <!-- (Omega/Omega_0)^2: thrusts and torques scale with it. -->
      <fcs_function name="fcs/rotor/speed-factor">
        <function><pow>
          <quotient><property>fcs/rotor/upper-omega-radps</property><value>167</value></quotient>
          <value>2</value>
        </pow></function>
      </fcs_function>
    </channel>

    <channel name="main rotor">
      <!-- Collective 0..1 -> thrust command 0..170 N at rotated speed (about 2 g for 8.2 kg),
           reached with a 0.05 s inflow/servo lag. -->
      <pure_gain name="fcs/rotor/collective-clipped">
        <input>fcs/motor-upper-cmd</input><gain>1</gain>
        <clipto><min>0</min><max>1</max></clipto>
      </pure_gain>
      <fcs_function name="fcs/rotor/main-thrust-cmd-N">
        <function><product>
          <value>170</value><property>fcs/var/thrust-scale-upper</property>
          <property>fcs/rotor/collective-clipped</property><property>fcs/rotor/speed-factor</property>
        </product></function>
      </fcs_function>
      <lag_filter name="fcs/rotor/main-thrust-lagged-N">
        <input>fcs/rotor/main-thrust-cmd-N</input><c1>20</c1>
      </lag_filter>
      <!-- Momentum-theory mass flow through the disc, mdot = sqrt(rho*A*T/2), A = pi*0.775^2:
           the heave damping (a descent raises the blades' angle of attack: +mdot*w), an
           estimate. -->
      <fcs_function name="fcs/rotor/mdot-kgps">
        <function><pow>
          <product>
            <value>0.5</value><value>515.3788184</value><property>atmosphere/rho-slugs_ft3</property>
            <value>1.887</value>
            <max><value>0</value><property>fcs/rotor/main-thrust-lagged-N</property></max>
          </product>
          <value>0.5</value>
        </pow></function>
      </fcs_function>
      <fcs_function name="fcs/rotor/main-thrust-N">
        <function><sum>
          <property>fcs/rotor/main-thrust-lagged-N</property>
          <product>
            <value>0.3048</value><property>fcs/rotor/mdot-kgps</property>
            <property>velocities/w-aero-fps</property>
          </product>
        </sum></function>
      </fcs_function>
      <!-- Flapping: tip-path-plane tilt relative to the shaft, a_pitch positive aft, a_roll
           positive towards +y; d(a)/dt = -(body rate) - (a - a_cyclic - a_blowback)/tau_f,
           tau_f = 0.05 s, a_cyclic = servo (+offset) x 8 deg. Blow-back: the advancing blade's
           extra lift flaps the disc away from the relative wind, a_blowback = k*(u, -v) with
           k = 2 (4 theta_0/3 - lambda)/(Omega R) = 1.6e-3 rad per m/s (blade-element hover
           estimate, theta_0 about 0.1 rad, lambda = 0.032). This speed stability with no
           attitude restoring moment is what makes the hover of a single-rotor helicopter
           unstable (a slowly growing pitch/roll-translation oscillation). -->
      <fcs_function name="fcs/tpp/roll-drive-rad">
        <function><difference>
          <product>
            <value>0.1396263402</value>
            <sum><property>fcs/servo-roll-cmd</property><property>fcs/var/servo-roll-offset</property></sum>
          </product>
          <product><value>0.05</value><property>velocities/p-rad_sec</property></product>
          <product><value>0.0004876800</value><property>velocities/v-aero-fps</property></product>
        </difference></function>
      </fcs_function>
      <fcs_function name="fcs/tpp/pitch-drive-rad">
        <function><difference>
          <product>
            <value>0.1396263402</value>
            <sum><property>fcs/servo-pitch-cmd</property><property>fcs/var/servo-pitch-offset</property></sum>
          </product>
          <product><value>0.05</value><property>velocities/q-rad_sec</property></product>
          <product><value>-0.0004876800</value><property>velocities/u-aero-fps</property></product>
        </difference></function>
      </fcs_function>
      <lag_filter name="fcs/tpp/roll-rad">
        <input>fcs/tpp/roll-drive-rad</input><c1>20</c1>
      </lag_filter>
      <lag_filter name="fcs/tpp/pitch-rad">
        <input>fcs/tpp/pitch-drive-rad</input><c1>20</c1>
      </lag_filter>
      <fcs_function name="fcs/rotor/main-fx-N">
        <function><product>
          <value>-1</value><property>fcs/rotor/main-thrust-N</property>
          <sin><property>fcs/tpp/pitch-rad</property></sin><cos><property>fcs/tpp/roll-rad</property></cos>
        </product></function>
      </fcs_function>
      <fcs_function name="fcs/rotor/main-fy-N">
        <function><product>
          <property>fcs/rotor/main-thrust-N</property><sin><property>fcs/tpp/roll-rad</property></sin>
        </product></function>
      </fcs_function>
      <fcs_function name="fcs/rotor/main-fz-N">
        <function><product>
          <value>-1</value><property>fcs/rotor/main-thrust-N</property>
          <cos><property>fcs/tpp/pitch-rad</property></cos><cos><property>fcs/tpp/roll-rad</property></cos>
        </product></function>
      </fcs_function>
      <!-- Hub spring of the stiff rotor head, K_beta = 54 N*m/rad (Gavrilets): a tilted disc
           also pulls the fuselage directly. -->
      <fcs_function name="fcs/rotor/hub-roll-moment-Nm">
        <function><product><value>54</value><property>fcs/tpp/roll-rad</property><property>fcs/rotor/speed-factor</property></product></function>
      </fcs_function>
      <fcs_function name="fcs/rotor/hub-pitch-moment-Nm">
        <function><product><value>54</value><property>fcs/tpp/pitch-rad</property><property>fcs/rotor/speed-factor</property></product></function>
      </fcs_function>
      <!-- Main rotor torque: profile part 4.5 N*m at 167 rad/s plus the induced power
           1.15*T*v_i / Omega, v_i = T/(2 mdot) (estimate: about 1.1 kW in hover). The rotor turns
           clockwise seen from above, so its reaction on the fuselage is -z (nose left). -->
      <fcs_function name="fcs/rotor/main-torque-Nm">
        <function><product>
          <property>fcs/var/torque-scale-upper</property>
          <sum>
            <product><value>4.5</value><property>fcs/rotor/speed-factor</property></product>
            <quotient>
              <product>
                <value>0.575</value>
                <property>fcs/rotor/main-thrust-lagged-N</property>
                <property>fcs/rotor/main-thrust-lagged-N</property>
              </product>
              <product>
                <max><value>1e-3</value><property>fcs/rotor/mdot-kgps</property></max>
                <max><value>1</value><property>fcs/rotor/upper-omega-radps</property></max>
              </product>
            </quotient>
          </sum>
        </product></function>
      </fcs_function>
    </channel>

    <channel name="tail rotor">
      <!-- Tail thrust towards body -y, 25 N * (2 cmd - 1) at rated speed, 0.9 m aft and 0.08 m
           above the CG: positive thrust gives a nose-right (+z) moment. The tail rotor's own
           inflow damping (an estimate, 0.5 N*s/m) acts on the side velocity at the tail,
           v - 0.91 r - 0.08 p, and gives the airframe its yaw damping. Disarmed, the tail
           pitch goes neutral: the Airframe zeroes the motor commands, which for the tail
           would otherwise mean full negative pitch while the rotor spools down. -->
      <fcs_function name="fcs/rotor/tail-thrust-N">
        <function><product>
          <value>25</value><property>fcs/var/thrust-scale-lower</property>
          <property>fcs/var/motor-scale-lower</property><property>fcs/rotor/speed-factor</property>
          <property>fcs/armed</property>
          <difference>
            <product><value>2</value><property>fcs/motor-lower-cmd</property></product>
            <value>1</value>
          </difference>
        </product></function>
        <clipto><min>-25</min><max>25</max></clipto>
      </fcs_function>
      <fcs_function name="fcs/rotor/tail-fy-N">
        <function><difference>
          <product><value>-1</value><property>fcs/rotor/tail-thrust-N</property></product>
          <product>
            <value>0.5</value><property>fcs/rotor/speed-factor</property>
            <sum>
              <product><value>0.3048</value><property>velocities/v-aero-fps</property></product>
              <product><value>-0.91</value><property>velocities/r-rad_sec</property></product>
              <product><value>-0.08</value><property>velocities/p-rad_sec</property></product>
            </sum>
          </product>
        </difference></function>
      </fcs_function>
      <!-- Shaft power over a 0.8 drive efficiency (a glow engine in the original: this is the
           power the engine delivers, reported in TruthState.power_w). -->
      <fcs_function name="fcs/rotor/power-W">
        <function><quotient>
          <product><property>fcs/rotor/main-torque-Nm</property><property>fcs/rotor/upper-omega-radps</property></product>
          <value>0.8</value>
        </quotient></function>
      </fcs_function>
    </channel>
  </system>

  <external_reactions>
    <force name="main-rotor-x" frame="BODY">
      <function><product><value>0.2248089431</value><property>fcs/rotor/main-fx-N</property></product></function>
      <location unit="M"><x>0</x><y>0</y><z>0.485</z></location>
      <direction><x>1</x><y>0</y><z>0</z></direction>
    </force>
    <force name="main-rotor-y" frame="BODY">
      <function><product><value>0.2248089431</value><property>fcs/rotor/main-fy-N</property></product></function>
      <location unit="M"><x>0</x><y>0</y><z>0.485</z></location>
      <direction><x>0</x><y>1</y><z>0</z></direction>
    </force>
    <force name="main-rotor-z" frame="BODY">
      <function><product><value>0.2248089431</value><property>fcs/rotor/main-fz-N</property></product></function>
      <location unit="M"><x>0</x><y>0</y><z>0.485</z></location>
      <direction><x>0</x><y>0</y><z>1</z></direction>
    </force>
    <force name="tail-rotor-y" frame="BODY">
      <function><product><value>0.2248089431</value><property>fcs/rotor/tail-fy-N</property></product></function>
      <location unit="M"><x>0.91</x><y>0</y><z>0.33</z></location>
      <direction><x>0</x><y>1</y><z>0</z></direction>
    </force>
    <moment name="hub-roll" frame="BODY">
      <function><product><value>0.7375621493</value><property>fcs/rotor/hub-roll-moment-Nm</property></product></function>
      <direction><x>1</x><y>0</y><z>0</z></direction>
    </moment>
    <moment name="hub-pitch" frame="BODY">
      <function><product><value>0.7375621493</value><property>fcs/rotor/hub-pitch-moment-Nm</property></product></function>
      <direction><x>0</x><y>1</y><z>0</z></direction>
    </moment>
    <moment name="main-rotor-torque" frame="BODY">
      <function><product><value>-0.7375621493</value><property>fcs/rotor/main-torque-Nm</property></product></function>
      <direction><x>0</x><y>0</y><z>1</z></direction>
    </moment>
  </external_reactions>

  <aerodynamics>
    <!-- Fuselage drag, F = -1/2 rho S v|v| per body axis with Gavrilets' effective areas
         S_x = 0.1, S_y = 0.22, S_z = 0.15 m^2 (1.0764, 2.3681, 1.6146 ft^2); lbf natively. -->
    <axis name="X">
      <function name="aero/force/fuselage-x-lbf">
        <product>
          <value>-0.5</value><property>atmosphere/rho-slugs_ft3</property><value>1.0764</value>
          <property>velocities/u-aero-fps</property><abs><property>velocities/u-aero-fps</property></abs>
        </product>
      </function>
    </axis>
    <axis name="Y">
      <function name="aero/force/fuselage-y-lbf">
        <product>
          <value>-0.5</value><property>atmosphere/rho-slugs_ft3</property><value>2.3681</value>
          <property>velocities/v-aero-fps</property><abs><property>velocities/v-aero-fps</property></abs>
        </product>
      </function>
    </axis>
    <axis name="Z">
      <function name="aero/force/fuselage-z-lbf">
        <product>
          <value>-0.5</value><property>atmosphere/rho-slugs_ft3</property><value>1.6146</value>
          <property>velocities/w-aero-fps</property><abs><property>velocities/w-aero-fps</property></abs>
        </product>
      </function>
    </axis>
    <axis name="ROLL"><function name="aero/moment/roll-lbsft"><value>0</value></function></axis>
  </aerodynamics>
</fdm_config>
