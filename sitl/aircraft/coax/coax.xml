<?xml version="1.0"?>
<!--
  UltraSwarm CoaX-class fixed-pitch coaxial toy helicopter.

  Equations, parameters, sign conventions and sources: README.md beside this file.
  Structural frame (JSBSim): metres, X aft, Y right, Z up, origin at the centre of the skids'
  bottom. Body frame: FRD. Rotor forces are computed in the <system> below in SI units and
  converted to lbf / lbf*ft only where they leave for <external_reactions>; JSBSim takes a
  function-driven external force magnitude in lbf whatever a unit attribute would say.
-->
<fdm_config name="coax" version="2.0" release="ALPHA">
  <fileheader>
    <author>UltraSwarm</author>
    <description>Fixed-pitch coaxial micro helicopter, CoaX figures (Fankhauser et al., IROS 2011)</description>
  </fileheader>

  <metrics>
    <!-- Reference values only: the rotor disc; no wing aerodynamics use them. -->
    <wingarea unit="M2">0.0919</wingarea>
    <wingspan unit="M">0.342</wingspan>
    <chord unit="M">0.27</chord>
    <htailarea unit="M2">0</htailarea>
    <htailarm unit="M">0</htailarm>
    <vtailarea unit="M2">0</vtailarea>
    <vtailarm unit="M">0</vtailarm>
    <location name="AERORP" unit="M"><x>0</x><y>0</y><z>0.090</z></location>
    <location name="EYEPOINT" unit="M"><x>0</x><y>0</y><z>0.090</z></location>
    <location name="VRP" unit="M"><x>0</x><y>0</y><z>0.090</z></location>
  </metrics>

  <mass_balance>
    <ixx unit="KG*M2">1.837e-3</ixx>
    <iyy unit="KG*M2">1.870e-3</iyy>
    <izz unit="KG*M2">2.779e-4</izz>
    <ixy unit="KG*M2">0</ixy>
    <ixz unit="KG*M2">0</ixz>
    <iyz unit="KG*M2">0</iyz>
    <emptywt unit="KG">0.302</emptywt>
    <!-- CG 0.09 m above the skids (an estimate: the CoaX carries battery and boards low). -->
    <location name="CG" unit="M"><x>0</x><y>0</y><z>0.090</z></location>
    <!-- Per-airframe payload / ballast: sitl/variation.py sets its weight and location through
         inertia/pointmass-weight-lbs[0] and inertia/pointmass-location-{X,Y,Z}-inches[0]. -->
    <pointmass name="payload">
      <weight unit="KG">0</weight>
      <location unit="M"><x>0</x><y>0</y><z>0.090</z></location>
    </pointmass>
  </mass_balance>

  <ground_reactions>
    <!-- Four skid-end contacts, STRUCTURE type: skids slide on static/dynamic friction (JSBSim's
         BOGEY type models a wheel whose side force needs slip, so a resting BOGEY creeps). Their
         names start with "skid": sitl/airframe.py reads them for the resting height. Per contact k = 190 N/m, c = 7.6 N*s/m: for 0.302 kg on four
         contacts the heave natural frequency is sqrt(4k/m) = 50 rad/s (8 Hz), damping ratio
         about 1 (no bounce), static deflection 3.9 mm; 50 rad/s * 2.5 ms = 0.125 keeps the
         400 Hz integration far from its stability limit. -->
    <contact type="STRUCTURE" name="skid_front_left">
      <location unit="M"><x>-0.080</x><y>-0.090</y><z>0</z></location>
      <static_friction>0.8</static_friction><dynamic_friction>0.5</dynamic_friction>
      <rolling_friction>0.5</rolling_friction>
      <spring_coeff unit="N/M">190</spring_coeff><damping_coeff unit="N/M/SEC">7.6</damping_coeff>
      <max_steer unit="DEG">0</max_steer><brake_group>NONE</brake_group><retractable>0</retractable>
    </contact>
    <contact type="STRUCTURE" name="skid_front_right">
      <location unit="M"><x>-0.080</x><y>0.090</y><z>0</z></location>
      <static_friction>0.8</static_friction><dynamic_friction>0.5</dynamic_friction>
      <rolling_friction>0.5</rolling_friction>
      <spring_coeff unit="N/M">190</spring_coeff><damping_coeff unit="N/M/SEC">7.6</damping_coeff>
      <max_steer unit="DEG">0</max_steer><brake_group>NONE</brake_group><retractable>0</retractable>
    </contact>
    <contact type="STRUCTURE" name="skid_aft_left">
      <location unit="M"><x>0.080</x><y>-0.090</y><z>0</z></location>
      <static_friction>0.8</static_friction><dynamic_friction>0.5</dynamic_friction>
      <rolling_friction>0.5</rolling_friction>
      <spring_coeff unit="N/M">190</spring_coeff><damping_coeff unit="N/M/SEC">7.6</damping_coeff>
      <max_steer unit="DEG">0</max_steer><brake_group>NONE</brake_group><retractable>0</retractable>
    </contact>
    <contact type="STRUCTURE" name="skid_aft_right">
      <location unit="M"><x>0.080</x><y>0.090</y><z>0</z></location>
      <static_friction>0.8</static_friction><dynamic_friction>0.5</dynamic_friction>
      <rolling_friction>0.5</rolling_friction>
      <spring_coeff unit="N/M">190</spring_coeff><damping_coeff unit="N/M/SEC">7.6</damping_coeff>
      <max_steer unit="DEG">0</max_steer><brake_group>NONE</brake_group><retractable>0</retractable>
    </contact>
    <!-- Other structure points (lower rotor disc rim and the top of the mast) so that a tipped-over or
         inverted helicopter rests on something and reports ground contact. -->
    <contact type="STRUCTURE" name="rotor_front">
      <location unit="M"><x>-0.171</x><y>0</y><z>0.193</z></location>
      <static_friction>0.8</static_friction><dynamic_friction>0.5</dynamic_friction>
      <spring_coeff unit="N/M">190</spring_coeff><damping_coeff unit="N/M/SEC">7.6</damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="rotor_aft">
      <location unit="M"><x>0.171</x><y>0</y><z>0.193</z></location>
      <static_friction>0.8</static_friction><dynamic_friction>0.5</dynamic_friction>
      <spring_coeff unit="N/M">190</spring_coeff><damping_coeff unit="N/M/SEC">7.6</damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="rotor_left">
      <location unit="M"><x>0</x><y>-0.171</y><z>0.193</z></location>
      <static_friction>0.8</static_friction><dynamic_friction>0.5</dynamic_friction>
      <spring_coeff unit="N/M">190</spring_coeff><damping_coeff unit="N/M/SEC">7.6</damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="rotor_right">
      <location unit="M"><x>0</x><y>0.171</y><z>0.193</z></location>
      <static_friction>0.8</static_friction><dynamic_friction>0.5</dynamic_friction>
      <spring_coeff unit="N/M">190</spring_coeff><damping_coeff unit="N/M/SEC">7.6</damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="mast_top">
      <location unit="M"><x>0</x><y>0</y><z>0.270</z></location>
      <static_friction>0.8</static_friction><dynamic_friction>0.5</dynamic_friction>
      <spring_coeff unit="N/M">190</spring_coeff><damping_coeff unit="N/M/SEC">7.6</damping_coeff>
    </contact>
  </ground_reactions>

  <system name="coax-rotors">
    <!-- Inputs: set by sitl/airframe.py from the ActuatorFrame. -->
    <property value="0">fcs/motor-upper-cmd</property>
    <property value="0">fcs/motor-lower-cmd</property>
    <property value="0">fcs/servo-roll-cmd</property>
    <property value="0">fcs/servo-pitch-cmd</property>
    <property value="0">fcs/armed</property>
    <!-- The flybar's rates feed its integrators before they are computed (a loop). -->
    <property value="0">fcs/flybar/beta-roll-rate</property>
    <property value="0">fcs/flybar/beta-pitch-rate</property>
    <!-- Per-airframe variation (sitl/variation.py writes these; 1 and 0 are the nominal
         airframe): motor constant (scales Omega_max), thrust factor k_T, drag-moment factor k_M
         per rotor, and the swashplate trim offsets as fractions of full tilt. -->
    <property value="1">fcs/var/motor-scale-upper</property>
    <property value="1">fcs/var/motor-scale-lower</property>
    <property value="1">fcs/var/thrust-scale-upper</property>
    <property value="1">fcs/var/thrust-scale-lower</property>
    <property value="1">fcs/var/torque-scale-upper</property>
    <property value="1">fcs/var/torque-scale-lower</property>
    <property value="0">fcs/var/servo-roll-offset</property>
    <property value="0">fcs/var/servo-pitch-offset</property>

    <channel name="parameters">
      <!-- Nominal CoaX figures (docs/reference.md) times the airframe's variation. -->
      <fcs_function name="fcs/param/omega-max-upper-radps">
        <function><product><value>320</value><property>fcs/var/motor-scale-upper</property></product></function>
      </fcs_function>
      <fcs_function name="fcs/param/omega-max-lower-radps">
        <function><product><value>320</value><property>fcs/var/motor-scale-lower</property></product></function>
      </fcs_function>
      <fcs_function name="fcs/param/kt-upper-Ns2">
        <function><product><value>2.26e-5</value><property>fcs/var/thrust-scale-upper</property></product></function>
      </fcs_function>
      <fcs_function name="fcs/param/kt-lower-Ns2">
        <function><product><value>3.15e-5</value><property>fcs/var/thrust-scale-lower</property></product></function>
      </fcs_function>
      <fcs_function name="fcs/param/km-upper-Nms2">
        <function><product><value>9.97e-7</value><property>fcs/var/torque-scale-upper</property></product></function>
      </fcs_function>
      <fcs_function name="fcs/param/km-lower-Nms2">
        <function><product><value>8.97e-7</value><property>fcs/var/torque-scale-lower</property></product></function>
      </fcs_function>
    </channel>

    <channel name="rotor speed">
      <pure_gain name="fcs/rotor/upper-cmd-clipped">
        <input>fcs/motor-upper-cmd</input><gain>1</gain>
        <clipto><min>0</min><max>1</max></clipto>
      </pure_gain>
      <pure_gain name="fcs/rotor/lower-cmd-clipped">
        <input>fcs/motor-lower-cmd</input><gain>1</gain>
        <clipto><min>0</min><max>1</max></clipto>
      </pure_gain>
      <fcs_function name="fcs/rotor/upper-omega-target-radps">
        <function><product>
          <property>fcs/rotor/upper-cmd-clipped</property>
          <property>fcs/param/omega-max-upper-radps</property>
          <property>fcs/armed</property>
        </product></function>
      </fcs_function>
      <fcs_function name="fcs/rotor/lower-omega-target-radps">
        <function><product>
          <property>fcs/rotor/lower-cmd-clipped</property>
          <property>fcs/param/omega-max-lower-radps</property>
          <property>fcs/armed</property>
        </product></function>
      </fcs_function>
      <!-- Motor + rotor first-order lag: C1 = 1/tau, tau_upper 0.185 s, tau_lower 0.115 s. -->
      <lag_filter name="fcs/rotor/upper-omega-radps">
        <input>fcs/rotor/upper-omega-target-radps</input><c1>5.405405405</c1>
      </lag_filter>
      <lag_filter name="fcs/rotor/lower-omega-radps">
        <input>fcs/rotor/lower-omega-target-radps</input><c1>8.695652174</c1>
      </lag_filter>
      <!-- The motors hold their speed relative to the fuselage; the air sees the rotor turn at
           that speed plus the body's yaw rate r about FRD z. The lower rotor's angular velocity
           is -Omega_l about FRD z (counter-clockwise from above), the upper's +Omega_u, so the
           air-relative speeds are Omega_l - r and Omega_u + r. Thrust and drag use them: this is
           the CoaX's aerodynamic yaw damping, dN/dr = -2 (kM_l Omega_l + kM_u Omega_u). -->
      <fcs_function name="fcs/rotor/upper-omega-air-radps">
        <function><sum>
          <property>fcs/rotor/upper-omega-radps</property><property>velocities/r-rad_sec</property>
        </sum></function>
      </fcs_function>
      <fcs_function name="fcs/rotor/lower-omega-air-radps">
        <function><difference>
          <property>fcs/rotor/lower-omega-radps</property><property>velocities/r-rad_sec</property>
        </difference></function>
      </fcs_function>
    </channel>

    <channel name="tip-path planes">
      <!-- Lower rotor: the swashplate sets the blades' cyclic pitch (servo command as a fraction
           of 15 deg, plus the airframe's trim offset); the tip-path plane follows the shaft and
           swashplate with the rotor's following time tau_l = 0.08 s. Relative to the body its
           tilt a obeys d(a)/dt = -(body rate) - (a - a_swash)/tau_l, the flapping equation of
           a rotor (it lags behind a turning shaft, which damps the body's rotation), i.e.
           a = (a_swash - tau_l*rate) / (tau_l s + 1): a lag filter C1 = 1/tau_l = 12.5 on
           a_swash - 0.08*rate. Tilt signs as for the upper rotor below. -->
      <fcs_function name="fcs/tpp/lower-roll-swash-rad">
        <function><product>
          <value>0.2617993878</value>
          <sum><property>fcs/servo-roll-cmd</property><property>fcs/var/servo-roll-offset</property></sum>
        </product></function>
        <clipto><min>-0.2617993878</min><max>0.2617993878</max></clipto>
      </fcs_function>
      <fcs_function name="fcs/tpp/lower-pitch-swash-rad">
        <function><product>
          <value>0.2617993878</value>
          <sum><property>fcs/servo-pitch-cmd</property><property>fcs/var/servo-pitch-offset</property></sum>
        </product></function>
        <clipto><min>-0.2617993878</min><max>0.2617993878</max></clipto>
      </fcs_function>
      <fcs_function name="fcs/tpp/lower-roll-drive-rad">
        <function><difference>
          <property>fcs/tpp/lower-roll-swash-rad</property>
          <product><value>0.08</value><property>velocities/p-rad_sec</property></product>
        </difference></function>
      </fcs_function>
      <fcs_function name="fcs/tpp/lower-pitch-drive-rad">
        <function><difference>
          <property>fcs/tpp/lower-pitch-swash-rad</property>
          <product><value>0.08</value><property>velocities/q-rad_sec</property></product>
        </difference></function>
      </fcs_function>
      <lag_filter name="fcs/tpp/lower-roll-rad">
        <input>fcs/tpp/lower-roll-drive-rad</input><c1>12.5</c1>
      </lag_filter>
      <lag_filter name="fcs/tpp/lower-pitch-rad">
        <input>fcs/tpp/lower-pitch-drive-rad</input><c1>12.5</c1>
      </lag_filter>
      <!-- Upper rotor: the stabiliser bar is a gyroscope that keeps its inertial attitude and
           relaxes to the shaft in tau_bar = 1.6 s; the upper rotor's tip-path plane follows it.
           beta = (beta_roll, beta_pitch) is the bar's tilt relative to the body as a small
           rotation about body x and y (roll positive = thrust towards +y, pitch positive =
           thrust aft). In body axes
             d(beta)/dt = -omega_xy - (omega x beta)_xy - beta/tau_bar,
           i.e. d(beta_roll)/dt  = -p + r*beta_pitch - beta_roll/tau_bar,
                d(beta_pitch)/dt = -q - r*beta_roll  - beta_pitch/tau_bar:
           body rates turn the body under the bar (a positive p drives beta_roll negative), and a
           yaw rate turns an existing tilt in body axes. Two integrators; each rate uses the
           previous step's tilts (dt/tau_bar = 1.6e-3). -->
      <integrator name="fcs/flybar/beta-roll-rad">
        <input>fcs/flybar/beta-roll-rate</input><c1>1</c1>
      </integrator>
      <integrator name="fcs/flybar/beta-pitch-rad">
        <input>fcs/flybar/beta-pitch-rate</input><c1>1</c1>
      </integrator>
      <fcs_function name="fcs/flybar/beta-roll-rate">
        <function><sum>
          <product><value>-1</value><property>velocities/p-rad_sec</property></product>
          <product><property>velocities/r-rad_sec</property><property>fcs/flybar/beta-pitch-rad</property></product>
          <product><value>-0.625</value><property>fcs/flybar/beta-roll-rad</property></product>
        </sum></function>
      </fcs_function>
      <fcs_function name="fcs/flybar/beta-pitch-rate">
        <function><sum>
          <product><value>-1</value><property>velocities/q-rad_sec</property></product>
          <product><value>-1</value><property>velocities/r-rad_sec</property><property>fcs/flybar/beta-roll-rad</property></product>
          <product><value>-0.625</value><property>fcs/flybar/beta-pitch-rad</property></product>
        </sum></function>
      </fcs_function>
    </channel>

    <channel name="rotor forces">
      <!-- Thrust T = kT * Omega^2 [N] along the tip-path-plane normal; for tilts (a_roll, a_pitch)
           the FRD unit normal is n = (-sin a_pitch cos a_roll, sin a_roll, -cos a_pitch cos a_roll). -->
      <fcs_function name="fcs/rotor/upper-thrust-N">
        <function><product>
          <property>fcs/param/kt-upper-Ns2</property>
          <property>fcs/rotor/upper-omega-air-radps</property>
          <property>fcs/rotor/upper-omega-air-radps</property>
        </product></function>
      </fcs_function>
      <fcs_function name="fcs/rotor/lower-thrust-N">
        <function><product>
          <property>fcs/param/kt-lower-Ns2</property>
          <property>fcs/rotor/lower-omega-air-radps</property>
          <property>fcs/rotor/lower-omega-air-radps</property>
        </product></function>
      </fcs_function>
      <fcs_function name="fcs/rotor/upper-fx-N">
        <function><product>
          <value>-1</value><property>fcs/rotor/upper-thrust-N</property>
          <sin><property>fcs/flybar/beta-pitch-rad</property></sin>
          <cos><property>fcs/flybar/beta-roll-rad</property></cos>
        </product></function>
      </fcs_function>
      <fcs_function name="fcs/rotor/upper-fy-N">
        <function><product>
          <property>fcs/rotor/upper-thrust-N</property>
          <sin><property>fcs/flybar/beta-roll-rad</property></sin>
        </product></function>
      </fcs_function>
      <fcs_function name="fcs/rotor/upper-fz-N">
        <function><product>
          <value>-1</value><property>fcs/rotor/upper-thrust-N</property>
          <cos><property>fcs/flybar/beta-pitch-rad</property></cos>
          <cos><property>fcs/flybar/beta-roll-rad</property></cos>
        </product></function>
      </fcs_function>
      <fcs_function name="fcs/rotor/lower-fx-N">
        <function><product>
          <value>-1</value><property>fcs/rotor/lower-thrust-N</property>
          <sin><property>fcs/tpp/lower-pitch-rad</property></sin>
          <cos><property>fcs/tpp/lower-roll-rad</property></cos>
        </product></function>
      </fcs_function>
      <fcs_function name="fcs/rotor/lower-fy-N">
        <function><product>
          <property>fcs/rotor/lower-thrust-N</property>
          <sin><property>fcs/tpp/lower-roll-rad</property></sin>
        </product></function>
      </fcs_function>
      <fcs_function name="fcs/rotor/lower-fz-N">
        <function><product>
          <value>-1</value><property>fcs/rotor/lower-thrust-N</property>
          <cos><property>fcs/tpp/lower-pitch-rad</property></cos>
          <cos><property>fcs/tpp/lower-roll-rad</property></cos>
        </product></function>
      </fcs_function>
      <!-- Drag reaction torques about the shaft [N*m], FRD z: the lower rotor turns
           counter-clockwise seen from above (reaction +z, nose right), the upper clockwise
           (reaction -z). -->
      <fcs_function name="fcs/rotor/yaw-moment-Nm">
        <function><difference>
          <product>
            <property>fcs/param/km-lower-Nms2</property>
            <property>fcs/rotor/lower-omega-air-radps</property>
            <property>fcs/rotor/lower-omega-air-radps</property>
          </product>
          <product>
            <property>fcs/param/km-upper-Nms2</property>
            <property>fcs/rotor/upper-omega-air-radps</property>
            <property>fcs/rotor/upper-omega-air-radps</property>
          </product>
        </difference></function>
      </fcs_function>
      <!-- Rotor translational ("ram") drag, an estimate from momentum theory: the rotors' mass
           flow mdot = rho*A*v_i, v_i = sqrt(T/(2 rho A)), is given the air-relative horizontal
           velocity, so D = -mdot*v = -sqrt(rho*A*T/2)*v, A = pi*0.171^2 = 0.0919 m^2 (one disc:
           the coaxial pair shares one stream tube). Applied between the hubs. -->
      <fcs_function name="fcs/rotor/ram-drag-coeff-Nspm">
        <function><pow>
          <product>
            <value>0.5</value>
            <value>515.3788184</value><property>atmosphere/rho-slugs_ft3</property>
            <value>0.0919</value>
            <sum><property>fcs/rotor/upper-thrust-N</property><property>fcs/rotor/lower-thrust-N</property></sum>
          </product>
          <value>0.5</value>
        </pow></function>
      </fcs_function>
      <fcs_function name="fcs/rotor/ram-drag-x-N">
        <function><product>
          <value>-0.3048</value><property>fcs/rotor/ram-drag-coeff-Nspm</property>
          <property>velocities/u-aero-fps</property>
        </product></function>
      </fcs_function>
      <fcs_function name="fcs/rotor/ram-drag-y-N">
        <function><product>
          <value>-0.3048</value><property>fcs/rotor/ram-drag-coeff-Nspm</property>
          <property>velocities/v-aero-fps</property>
        </product></function>
      </fcs_function>
      <!-- Electrical power: shaft power (drag torque x motor speed) per rotor over an overall efficiency of 0.665,
           chosen so that the nominal hover draws the reference 36 W. -->
      <fcs_function name="fcs/rotor/power-W">
        <function><quotient>
          <sum>
            <product>
              <property>fcs/param/km-upper-Nms2</property>
              <property>fcs/rotor/upper-omega-air-radps</property>
              <property>fcs/rotor/upper-omega-air-radps</property>
              <property>fcs/rotor/upper-omega-radps</property>
            </product>
            <product>
              <property>fcs/param/km-lower-Nms2</property>
              <property>fcs/rotor/lower-omega-air-radps</property>
              <property>fcs/rotor/lower-omega-air-radps</property>
              <property>fcs/rotor/lower-omega-radps</property>
            </product>
          </sum>
          <value>0.665</value>
        </quotient></function>
      </fcs_function>
    </channel>
  </system>

  <external_reactions>
    <!-- N -> lbf: 0.2248089431; N*m -> lbf*ft: 0.7375621493. Directions are body FRD axes. -->
    <force name="upper-rotor-x" frame="BODY">
      <function><product><value>0.2248089431</value><property>fcs/rotor/upper-fx-N</property></product></function>
      <location unit="M"><x>0</x><y>0</y><z>0.255</z></location>
      <direction><x>1</x><y>0</y><z>0</z></direction>
    </force>
    <force name="upper-rotor-y" frame="BODY">
      <function><product><value>0.2248089431</value><property>fcs/rotor/upper-fy-N</property></product></function>
      <location unit="M"><x>0</x><y>0</y><z>0.255</z></location>
      <direction><x>0</x><y>1</y><z>0</z></direction>
    </force>
    <force name="upper-rotor-z" frame="BODY">
      <function><product><value>0.2248089431</value><property>fcs/rotor/upper-fz-N</property></product></function>
      <location unit="M"><x>0</x><y>0</y><z>0.255</z></location>
      <direction><x>0</x><y>0</y><z>1</z></direction>
    </force>
    <force name="lower-rotor-x" frame="BODY">
      <function><product><value>0.2248089431</value><property>fcs/rotor/lower-fx-N</property></product></function>
      <location unit="M"><x>0</x><y>0</y><z>0.193</z></location>
      <direction><x>1</x><y>0</y><z>0</z></direction>
    </force>
    <force name="lower-rotor-y" frame="BODY">
      <function><product><value>0.2248089431</value><property>fcs/rotor/lower-fy-N</property></product></function>
      <location unit="M"><x>0</x><y>0</y><z>0.193</z></location>
      <direction><x>0</x><y>1</y><z>0</z></direction>
    </force>
    <force name="lower-rotor-z" frame="BODY">
      <function><product><value>0.2248089431</value><property>fcs/rotor/lower-fz-N</property></product></function>
      <location unit="M"><x>0</x><y>0</y><z>0.193</z></location>
      <direction><x>0</x><y>0</y><z>1</z></direction>
    </force>
    <force name="rotor-ram-drag-x" frame="BODY">
      <function><product><value>0.2248089431</value><property>fcs/rotor/ram-drag-x-N</property></product></function>
      <location unit="M"><x>0</x><y>0</y><z>0.224</z></location>
      <direction><x>1</x><y>0</y><z>0</z></direction>
    </force>
    <force name="rotor-ram-drag-y" frame="BODY">
      <function><product><value>0.2248089431</value><property>fcs/rotor/ram-drag-y-N</property></product></function>
      <location unit="M"><x>0</x><y>0</y><z>0.224</z></location>
      <direction><x>0</x><y>1</y><z>0</z></direction>
    </force>
    <moment name="rotor-yaw" frame="BODY">
      <function><product><value>0.7375621493</value><property>fcs/rotor/yaw-moment-Nm</property></product></function>
      <direction><x>0</x><y>0</y><z>1</z></direction>
    </moment>
  </external_reactions>

  <aerodynamics>
    <!-- Fuselage drag per body axis: F = -1/2 rho Cd A v|v|, Cd 1.05, A 0.02 m^2 = 0.21528 ft^2,
         on the air-relative body velocity (wind and turbulence included); evaluated natively in
         slug/ft^3, ft/s and ft^2, so the result is lbf. Acts at the AERORP, the CG. -->
    <axis name="X">
      <function name="aero/force/fuselage-x-lbf">
        <product>
          <value>-0.5</value><property>atmosphere/rho-slugs_ft3</property>
          <value>1.05</value><value>0.21528</value>
          <property>velocities/u-aero-fps</property>
          <abs><property>velocities/u-aero-fps</property></abs>
        </product>
      </function>
    </axis>
    <axis name="Y">
      <function name="aero/force/fuselage-y-lbf">
        <product>
          <value>-0.5</value><property>atmosphere/rho-slugs_ft3</property>
          <value>1.05</value><value>0.21528</value>
          <property>velocities/v-aero-fps</property>
          <abs><property>velocities/v-aero-fps</property></abs>
        </product>
      </function>
    </axis>
    <axis name="Z">
      <function name="aero/force/fuselage-z-lbf">
        <product>
          <value>-0.5</value><property>atmosphere/rho-slugs_ft3</property>
          <value>1.05</value><value>0.21528</value>
          <property>velocities/w-aero-fps</property>
          <abs><property>velocities/w-aero-fps</property></abs>
        </product>
      </function>
    </axis>
    <!-- No aerodynamic moments (the fuselage drag acts at the CG); declared so that JSBSim
         knows the moment axes are body axes. -->
    <axis name="ROLL"><function name="aero/moment/roll-lbsft"><value>0</value></function></axis>
  </aerodynamics>
</fdm_config>
