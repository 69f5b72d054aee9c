<?xml version="1.0"?>
<!--
  "ultra": a JSBSim model written for runway-sitl of a ~10 m span, twin-engine cargo UAV in the
  class of the ULTRA flown by Tsapparellas et al. (2024). It is not a model of that aircraft: the
  numbers are textbook estimates for a high-wing, aspect-ratio-12.5 airframe of 200 kg, chosen so
  that it can fly every glideslope from 4 to 10 degrees at a safe approach speed.

  Why it looks the way it does:
  - Steep approaches (10 deg at 22 m/s needs a drag-to-lift ratio of about 0.18 at idle) need drag
    devices: full flaps plus large airbrakes (fcs/speedbrake-cmd-norm) that add drag, not lift loss.
  - Propulsion is two electric motors modelled as external forces: static thrust falling linearly
    with true airspeed to zero at the propeller's pitch speed, behind a first-order motor lag, and
    in proportion to the air density (thrust lapse). A fixed-pitch propeller at a given propeller
    speed and advance ratio gives T = C_T(J) rho n^2 D^4: at equal propeller speed thrust scales with
    rho / rho0 (atmosphere/sigma), and the pitch speed, a kinematic limit, stays a true airspeed.
    This keeps the model self-contained (no engine or propeller tables borrowed from elsewhere).
  - The aerodynamic reference point is the centre of gravity, so the pitching-moment coefficients
    below are about the CG and their static margin can be read off directly (Cm_alpha/CL_alpha).

  Figures (see README, "The aircraft"): mass 200 kg, span 10 m, wing area 8 m^2, 1 g stall 32 kt
  clean (CLmax 1.5) and 27 kt with full flaps (CLmax 2.0), approach 43 kt (22 m/s) by default,
  cruise 54 kt (28 m/s).
-->
<fdm_config name="ultra" version="2.0" release="ALPHA"
            xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
            xsi:noNamespaceSchemaLocation="http://jsbsim.sourceforge.net/JSBSim.xsd">

  <fileheader>
    <author>runway-sitl</author>
    <description>Twin-engine 10 m span cargo UAV for steep vision-led approaches</description>
  </fileheader>

  <metrics>
    <wingarea unit="M2"> 8.0 </wingarea>
    <wingspan unit="M"> 10.0 </wingspan>
    <chord unit="M"> 0.8 </chord>
    <htailarea unit="M2"> 1.4 </htailarea>
    <htailarm unit="M"> 2.6 </htailarm>
    <vtailarea unit="M2"> 0.9 </vtailarea>
    <vtailarm unit="M"> 2.6 </vtailarm>
    <location name="AERORP" unit="M"> <x> 2.0 </x> <y> 0 </y> <z> 0 </z> </location>
    <location name="EYEPOINT" unit="M"> <x> 0.4 </x> <y> 0 </y> <z> 0.1 </z> </location>
    <location name="VRP" unit="M"> <x> 2.0 </x> <y> 0 </y> <z> 0 </z> </location>
  </metrics>

  <mass_balance>
    <!-- Radii of gyration 0.25 (roll), 0.38 (pitch), 0.39 (yaw) of span/length: Roskam's values
         for twin-engine light aircraft. -->
    <ixx unit="KG*M2"> 312 </ixx>
    <iyy unit="KG*M2"> 260 </iyy>
    <izz unit="KG*M2"> 487 </izz>
    <emptywt unit="KG"> 200 </emptywt>
    <location name="CG" unit="M"> <x> 2.0 </x> <y> 0 </y> <z> 0 </z> </location>
  </mass_balance>

  <ground_reactions>
    <!-- Tricycle gear 0.7 m below the CG; mains 0.25 m behind it carry ~83 % of the weight. -->
    <contact type="BOGEY" name="NOSE">
      <location unit="M"> <x> 0.8 </x> <y> 0 </y> <z> -0.7 </z> </location>
      <static_friction> 0.8 </static_friction>
      <dynamic_friction> 0.5 </dynamic_friction>
      <rolling_friction> 0.02 </rolling_friction>
      <spring_coeff unit="N/M"> 12000 </spring_coeff>
      <damping_coeff unit="N/M/SEC"> 1800 </damping_coeff>
      <max_steer unit="DEG"> 25 </max_steer>
      <brake_group> NONE </brake_group>
      <retractable>0</retractable>
    </contact>
    <contact type="BOGEY" name="LEFT_MAIN">
      <location unit="M"> <x> 2.25 </x> <y> -1.0 </y> <z> -0.7 </z> </location>
      <static_friction> 0.8 </static_friction>
      <dynamic_friction> 0.5 </dynamic_friction>
      <rolling_friction> 0.02 </rolling_friction>
      <spring_coeff unit="N/M"> 30000 </spring_coeff>
      <damping_coeff unit="N/M/SEC"> 4000 </damping_coeff>
      <max_steer unit="DEG"> 0 </max_steer>
      <brake_group> LEFT </brake_group>
      <retractable>0</retractable>
    </contact>
    <contact type="BOGEY" name="RIGHT_MAIN">
      <location unit="M"> <x> 2.25 </x> <y> 1.0 </y> <z> -0.7 </z> </location>
      <static_friction> 0.8 </static_friction>
      <dynamic_friction> 0.5 </dynamic_friction>
      <rolling_friction> 0.02 </rolling_friction>
      <spring_coeff unit="N/M"> 30000 </spring_coeff>
      <damping_coeff unit="N/M/SEC"> 4000 </damping_coeff>
      <max_steer unit="DEG"> 0 </max_steer>
      <brake_group> RIGHT </brake_group>
      <retractable>0</retractable>
    </contact>
    <!-- Structure points: touching the ground with any of these is a crash. -->
    <contact type="STRUCTURE" name="TAIL">
      <location unit="M"> <x> 4.5 </x> <y> 0 </y> <z> -0.1 </z> </location>
      <static_friction> 0.8 </static_friction>
      <dynamic_friction> 0.5 </dynamic_friction>
      <spring_coeff unit="N/M"> 30000 </spring_coeff>
      <damping_coeff unit="N/M/SEC"> 6000 </damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="NOSE_STRUCT">
      <location unit="M"> <x> 0.2 </x> <y> 0 </y> <z> -0.35 </z> </location>
      <static_friction> 0.8 </static_friction>
      <dynamic_friction> 0.5 </dynamic_friction>
      <spring_coeff unit="N/M"> 30000 </spring_coeff>
      <damping_coeff unit="N/M/SEC"> 6000 </damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="LEFT_WINGTIP">
      <location unit="M"> <x> 2.0 </x> <y> -5.0 </y> <z> 0.5 </z> </location>
      <static_friction> 0.8 </static_friction>
      <dynamic_friction> 0.5 </dynamic_friction>
      <spring_coeff unit="N/M"> 30000 </spring_coeff>
      <damping_coeff unit="N/M/SEC"> 6000 </damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="RIGHT_WINGTIP">
      <location unit="M"> <x> 2.0 </x> <y> 5.0 </y> <z> 0.5 </z> </location>
      <static_friction> 0.8 </static_friction>
      <dynamic_friction> 0.5 </dynamic_friction>
      <spring_coeff unit="N/M"> 30000 </spring_coeff>
      <damping_coeff unit="N/M/SEC"> 6000 </damping_coeff>
    </contact>
  </ground_reactions>

  <propulsion/>

  <flight_control name="ultra-fcs">
    <!-- Normalised commands in, surface positions out, with servo rate limits. -->
    <channel name="pitch">
      <actuator name="fcs/elevator-actuator">
        <input>fcs/elevator-cmd-norm</input>
        <rate_limit> 3.0 </rate_limit>
        <clipto> <min> -1 </min> <max> 1 </max> </clipto>
        <output>fcs/elevator-pos-norm</output>
      </actuator>
      <pure_gain name="fcs/elevator-rad">
        <input>fcs/elevator-pos-norm</input>
        <gain> 0.4363 </gain> <!-- +-25 deg; positive is trailing edge down (nose down) -->
        <output>fcs/elevator-pos-rad</output>
      </pure_gain>
    </channel>
    <channel name="roll">
      <actuator name="fcs/aileron-actuator">
        <input>fcs/aileron-cmd-norm</input>
        <rate_limit> 3.0 </rate_limit>
        <clipto> <min> -1 </min> <max> 1 </max> </clipto>
        <output>fcs/right-aileron-pos-norm</output>
      </actuator>
      <pure_gain name="fcs/aileron-rad">
        <input>fcs/right-aileron-pos-norm</input>
        <gain> 0.3491 </gain> <!-- +-20 deg; positive rolls right -->
        <output>fcs/right-aileron-pos-rad</output>
      </pure_gain>
    </channel>
    <channel name="yaw">
      <actuator name="fcs/rudder-actuator">
        <input>fcs/rudder-cmd-norm</input>
        <rate_limit> 3.0 </rate_limit>
        <clipto> <min> -1 </min> <max> 1 </max> </clipto>
        <output>fcs/rudder-pos-norm</output>
      </actuator>
      <pure_gain name="fcs/rudder-rad">
        <input>fcs/rudder-pos-norm</input>
        <gain> 0.4363 </gain> <!-- +-25 deg; positive yaws the nose right -->
        <output>fcs/rudder-pos-rad</output>
      </pure_gain>
    </channel>
    <channel name="high-lift and drag">
      <actuator name="fcs/flap-actuator">
        <input>fcs/flap-cmd-norm</input>
        <rate_limit> 0.2 </rate_limit> <!-- 5 s from up to full -->
        <clipto> <min> 0 </min> <max> 1 </max> </clipto>
        <output>fcs/flap-pos-norm</output>
      </actuator>
      <actuator name="fcs/speedbrake-actuator">
        <input>fcs/speedbrake-cmd-norm</input>
        <rate_limit> 1.0 </rate_limit>
        <clipto> <min> 0 </min> <max> 1 </max> </clipto>
        <output>fcs/speedbrake-pos-norm</output>
      </actuator>
    </channel>
    <channel name="motors">
      <!-- Electric motors and propellers respond in about 0.3 s. -->
      <actuator name="fcs/throttle-actuator">
        <input>fcs/throttle-cmd-norm</input>
        <lag> 3.0 </lag>
        <clipto> <min> 0 </min> <max> 1 </max> </clipto>
        <output>fcs/throttle-pos-norm</output>
      </actuator>
      <fcs_function name="propulsion/thrust-per-motor-n">
        <!-- T = T_static * throttle * sigma * max(0, 1 - V_true / V_pitch): T_static 450 N at sea
             level, V_pitch 60 m/s, sigma = rho / rho0. -->
        <function>
          <product>
            <value> 450.0 </value>
            <property>fcs/throttle-pos-norm</property>
            <property>atmosphere/sigma</property>
            <max>
              <value> 0.0 </value>
              <difference>
                <value> 1.0 </value>
                <quotient>
                  <property>velocities/vt-fps</property>
                  <value> 196.85 </value>
                </quotient>
              </difference>
            </max>
          </product>
        </function>
      </fcs_function>
      <pure_gain name="propulsion/thrust-per-motor-lbs">
        <input>propulsion/thrust-per-motor-n</input>
        <gain> 0.224809 </gain>
      </pure_gain>
    </channel>
  </flight_control>

  <external_reactions>
    <property>fcs/throttle-cmd-norm</property>
    <force name="left-motor" frame="BODY" unit="LBS">
      <function> <property>propulsion/thrust-per-motor-lbs</property> </function>
      <location unit="M"> <x> 1.6 </x> <y> -1.5 </y> <z> 0.3 </z> </location>
      <direction> <x> 1 </x> <y> 0 </y> <z> 0 </z> </direction>
    </force>
    <force name="right-motor" frame="BODY" unit="LBS">
      <function> <property>propulsion/thrust-per-motor-lbs</property> </function>
      <location unit="M"> <x> 1.6 </x> <y> 1.5 </y> <z> 0.3 </z> </location>
      <direction> <x> 1 </x> <y> 0 </y> <z> 0 </z> </direction>
    </force>
  </external_reactions>

  <aerodynamics>
    <axis name="LIFT">
      <function name="aero/force/Lift_alpha">
        <description>Lift due to alpha, with a stall break near 14 deg</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <table>
            <independentVar>aero/alpha-rad</independentVar>
            <tableData>
              -0.30  -1.00
              -0.20  -0.79
               0.00   0.25
               0.22   1.394
               0.25   1.50
               0.28   1.45
               0.35   1.15
               0.60   0.95
               1.20   0.40
            </tableData>
          </table>
        </product>
      </function>
      <function name="aero/force/Lift_flap">
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>fcs/flap-pos-norm</property>
          <value> 0.50 </value>
        </product>
      </function>
      <function name="aero/force/Lift_elevator">
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>fcs/elevator-pos-rad</property>
          <value> 0.40 </value>
        </product>
      </function>
      <function name="aero/force/Lift_q">
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>aero/ci2vel</property>
          <property>velocities/q-aero-rad_sec</property>
          <value> 7.0 </value>
        </product>
      </function>
      <function name="aero/force/Lift_ground_effect">
        <description>Lift gain in ground effect, below about half a span</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <table>
            <independentVar>aero/h_b-mac-ft</independentVar>
            <tableData>
              0.0  0.10
              0.1  0.06
              0.3  0.02
              0.5  0.00
            </tableData>
          </table>
        </product>
      </function>
    </axis>

    <axis name="DRAG">
      <function name="aero/force/Drag_basic">
        <description>Parasite drag with fixed gear</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <value> 0.035 </value>
        </product>
      </function>
      <function name="aero/force/Drag_induced">
        <description>k = 1/(pi AR e), AR 12.5, e 0.8</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>aero/cl-squared</property>
          <value> 0.0318 </value>
        </product>
      </function>
      <function name="aero/force/Drag_stall">
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <table>
            <independentVar>aero/alpha-rad</independentVar>
            <tableData>
              0.22  0.00
              0.30  0.10
              0.60  0.60
              1.20  1.20
            </tableData>
          </table>
        </product>
      </function>
      <function name="aero/force/Drag_flap">
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>fcs/flap-pos-norm</property>
          <value> 0.045 </value>
        </product>
      </function>
      <function name="aero/force/Drag_speedbrake">
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>fcs/speedbrake-pos-norm</property>
          <value> 0.12 </value>
        </product>
      </function>
      <function name="aero/force/Drag_beta">
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>aero/beta-rad</property>
          <property>aero/beta-rad</property>
          <value> 0.25 </value>
        </product>
      </function>
    </axis>

    <axis name="SIDE">
      <function name="aero/force/Side_beta">
        <description>Linear for small sideslip, bounded beyond 20 deg (tables hold the end values)</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <table>
            <independentVar>aero/beta-rad</independentVar>
            <tableData>
              -1.57   0.20
              -0.35   0.14
               0.00   0.00
               0.35  -0.14
               1.57  -0.20
            </tableData>
          </table>
        </product>
      </function>
      <function name="aero/force/Side_rudder">
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>fcs/rudder-pos-rad</property>
          <value> -0.20 </value>
        </product>
      </function>
    </axis>

    <axis name="ROLL">
      <function name="aero/moment/Roll_beta">
        <description>Dihedral effect, Cl_beta -0.08/rad for small sideslip, fading at large sideslip</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <table>
            <independentVar>aero/beta-rad</independentVar>
            <tableData>
              -1.57   0.008
              -0.35   0.028
               0.00   0.000
               0.35  -0.028
               1.57  -0.008
            </tableData>
          </table>
        </product>
      </function>
      <function name="aero/moment/Roll_damp">
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>aero/bi2vel</property>
          <property>velocities/p-aero-rad_sec</property>
          <value> -0.50 </value>
        </product>
      </function>
      <function name="aero/moment/Roll_yaw">
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>aero/bi2vel</property>
          <property>velocities/r-aero-rad_sec</property>
          <value> 0.12 </value>
        </product>
      </function>
      <function name="aero/moment/Roll_aileron">
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>fcs/right-aileron-pos-rad</property>
          <value> 0.15 </value>
        </product>
      </function>
      <function name="aero/moment/Roll_rudder">
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>fcs/rudder-pos-rad</property>
          <value> -0.005 </value>
        </product>
      </function>
    </axis>

    <axis name="PITCH">
      <function name="aero/moment/Pitch_basic">
        <description>Cm0 + Cm_alpha * alpha; static margin 0.19 with CL_alpha 5.2</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/cbarw-ft</property>
          <sum>
            <value> 0.04 </value>
            <product>
              <property>aero/alpha-rad</property>
              <value> -1.0 </value>
            </product>
          </sum>
        </product>
      </function>
      <function name="aero/moment/Pitch_damp">
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/cbarw-ft</property>
          <property>aero/ci2vel</property>
          <property>velocities/q-aero-rad_sec</property>
          <value> -15.0 </value>
        </product>
      </function>
      <function name="aero/moment/Pitch_alphadot">
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/cbarw-ft</property>
          <property>aero/ci2vel</property>
          <property>aero/alphadot-rad_sec</property>
          <value> -5.0 </value>
        </product>
      </function>
      <function name="aero/moment/Pitch_elevator">
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/cbarw-ft</property>
          <property>fcs/elevator-pos-rad</property>
          <value> -1.30 </value>
        </product>
      </function>
      <function name="aero/moment/Pitch_flap">
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/cbarw-ft</property>
          <property>fcs/flap-pos-norm</property>
          <value> -0.06 </value>
        </product>
      </function>
    </axis>

    <axis name="YAW">
      <function name="aero/moment/Yaw_beta">
        <description>Weathercock stability, Cn_beta 0.07/rad for small sideslip, bounded beyond</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <table>
            <independentVar>aero/beta-rad</independentVar>
            <tableData>
              -1.57  -0.030
              -0.35  -0.0245
               0.00   0.000
               0.35   0.0245
               1.57   0.030
            </tableData>
          </table>
        </product>
      </function>
      <function name="aero/moment/Yaw_damp">
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>aero/bi2vel</property>
          <property>velocities/r-aero-rad_sec</property>
          <value> -0.12 </value>
        </product>
      </function>
      <function name="aero/moment/Yaw_roll">
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>aero/bi2vel</property>
          <property>velocities/p-aero-rad_sec</property>
          <value> -0.03 </value>
        </product>
      </function>
      <function name="aero/moment/Yaw_rudder">
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>fcs/rudder-pos-rad</property>
          <value> 0.09 </value>
        </product>
      </function>
      <function name="aero/moment/Yaw_aileron">
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>fcs/right-aileron-pos-rad</property>
          <value> -0.005 </value>
        </product>
      </function>
    </axis>
  </aerodynamics>
</fdm_config>
