<?xml version="1.0"?>
<!--
  Skywalker X8 flying wing for fwexp.

  Coefficients: Gryte, Hann, Alam, Rohac, Johansen, Fossen, "Aerodynamic modeling of the
  Skywalker X8 Fixed-Wing UAV", ICUAS 2018, as shipped in PyFly 0.1.2 (x8_param.mat), the
  simulator of Bohn et al. 2019. Written to match PyFly's force model so that the two can be
  compared; the differences that remain are listed in docs/X8_MODEL.md.

  Conventions chosen (see ../../../../docs/X8_MODEL.md):
  - Pitch damping C_mq is non-dimensionalised with the SPAN (aero/bi2vel), as PyFly does.
    C_Lq and C_Dq use the chord (aero/ci2vel).
  - Lift, drag and side force are in the wind frame (JSBSim DRAG/SIDE/LIFT), moments in body
    axes about the CG; the aero reference point is the CG (the source has no moment arms).
  - Ixz is written negative because JSBSim negates the cross products it reads; with this
    sign a pure roll moment gives r_dot/p_dot = Jxz/Jz = +1.06, as in PyFly.
  - Virtual commands fcs/aileron-cmd-norm and fcs/elevator-cmd-norm (-1..1, 30 deg at full
    scale) are mixed to elevons: right = de - da, left = de + da, each limited to -30..+35 deg.
    +de = trailing edge down = nose down; +da = left elevon down = positive (right) roll.
  - Thrust follows PyFly's law T = 0.5 rho S_prop C_prop Vd (Vd - Va), Vd = Va + dt (k_motor - Va),
    as an external force through the CG, and the propeller torque -k_T_P (k_Omega dt)^2 adds to
    the roll moment. A zero-power engine exists only so JSBSim's trim can move the throttle.
-->
<fdm_config name="x8" version="2.0" release="BETA"
            xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
            xsi:noNamespaceSchemaLocation="http://jsbsim.sourceforge.net/JSBSim.xsd">

  <fileheader>
    <author>fwexp</author>
    <description>Skywalker X8 flying wing (Gryte et al. 2018 coefficients, PyFly conventions)</description>
    <reference refID="Gryte2018" author="Gryte, Hann, Alam, Rohac, Johansen, Fossen"
               title="Aerodynamic modeling of the Skywalker X8 Fixed-Wing UAV" date="2018"/>
  </fileheader>

  <metrics>
    <wingarea unit="M2"> 0.75 </wingarea>
    <wingspan unit="M"> 2.1 </wingspan>
    <chord unit="M"> 0.357143 </chord>
    <htailarea unit="M2"> 0 </htailarea>
    <htailarm unit="M"> 0 </htailarm>
    <vtailarea unit="M2"> 0 </vtailarea>
    <vtailarm unit="M"> 0 </vtailarm>
    <location name="AERORP" unit="M"> <x> 0 </x> <y> 0 </y> <z> 0 </z> </location>
    <location name="EYEPOINT" unit="M"> <x> 0 </x> <y> 0 </y> <z> 0 </z> </location>
    <location name="VRP" unit="M"> <x> 0 </x> <y> 0 </y> <z> 0 </z> </location>
  </metrics>

  <mass_balance>
    <ixx unit="KG*M2"> 1.229 </ixx>
    <iyy unit="KG*M2"> 0.1702 </iyy>
    <izz unit="KG*M2"> 0.8808 </izz>
    <ixz unit="KG*M2"> -0.9343 </ixz>
    <emptywt unit="KG"> 3.364 </emptywt>
    <location name="CG" unit="M"> <x> 0 </x> <y> 0 </y> <z> 0 </z> </location>
    <!-- Massless ballast for fwexp's model perturbation (fwexp/sim/perturb.py sets their weights
         and locations at run time to change mass, inertia and CG); keep them the last point masses. -->
    <pointmass name="perturb-ballast-0"> <weight unit="LBS"> 0 </weight>
      <location unit="M"> <x> 0 </x> <y> 0 </y> <z> 0 </z> </location> </pointmass>
    <pointmass name="perturb-ballast-1"> <weight unit="LBS"> 0 </weight>
      <location unit="M"> <x> 0 </x> <y> 0 </y> <z> 0 </z> </location> </pointmass>
    <pointmass name="perturb-ballast-2"> <weight unit="LBS"> 0 </weight>
      <location unit="M"> <x> 0 </x> <y> 0 </y> <z> 0 </z> </location> </pointmass>
    <pointmass name="perturb-ballast-3"> <weight unit="LBS"> 0 </weight>
      <location unit="M"> <x> 0 </x> <y> 0 </y> <z> 0 </z> </location> </pointmass>
    <pointmass name="perturb-ballast-4"> <weight unit="LBS"> 0 </weight>
      <location unit="M"> <x> 0 </x> <y> 0 </y> <z> 0 </z> </location> </pointmass>
    <pointmass name="perturb-ballast-5"> <weight unit="LBS"> 0 </weight>
      <location unit="M"> <x> 0 </x> <y> 0 </y> <z> 0 </z> </location> </pointmass>
    <pointmass name="perturb-ballast-6"> <weight unit="LBS"> 0 </weight>
      <location unit="M"> <x> 0 </x> <y> 0 </y> <z> 0 </z> </location> </pointmass>
    <pointmass name="perturb-ballast-7"> <weight unit="LBS"> 0 </weight>
      <location unit="M"> <x> 0 </x> <y> 0 </y> <z> 0 </z> </location> </pointmass>
    <pointmass name="perturb-ballast-8"> <weight unit="LBS"> 0 </weight>
      <location unit="M"> <x> 0 </x> <y> 0 </y> <z> 0 </z> </location> </pointmass>
    <pointmass name="perturb-ballast-9"> <weight unit="LBS"> 0 </weight>
      <location unit="M"> <x> 0 </x> <y> 0 </y> <z> 0 </z> </location> </pointmass>
  </mass_balance>

  <!-- Three structure points so that ground contact is detected; the environment ends an
       episode at its altitude floor long before they touch. -->
  <ground_reactions>
    <contact type="STRUCTURE" name="NOSE">
      <location unit="M"> <x> -0.4 </x> <y> 0 </y> <z> 0.1 </z> </location>
      <static_friction> 0.8 </static_friction> <dynamic_friction> 0.5 </dynamic_friction>
      <spring_coeff unit="N/M"> 2000 </spring_coeff> <damping_coeff unit="N/M/SEC"> 200 </damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="LEFT_TIP">
      <location unit="M"> <x> 0.3 </x> <y> -1.05 </y> <z> 0.05 </z> </location>
      <static_friction> 0.8 </static_friction> <dynamic_friction> 0.5 </dynamic_friction>
      <spring_coeff unit="N/M"> 2000 </spring_coeff> <damping_coeff unit="N/M/SEC"> 200 </damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="RIGHT_TIP">
      <location unit="M"> <x> 0.3 </x> <y> 1.05 </y> <z> 0.05 </z> </location>
      <static_friction> 0.8 </static_friction> <dynamic_friction> 0.5 </dynamic_friction>
      <spring_coeff unit="N/M"> 2000 </spring_coeff> <damping_coeff unit="N/M/SEC"> 200 </damping_coeff>
    </contact>
  </ground_reactions>

  <propulsion>
    <engine file="x8_trim_handle">
      <thruster file="x8_direct">
        <location unit="M"> <x> 0 </x> <y> 0 </y> <z> 0 </z> </location>
        <orient unit="DEG"> <roll> 0 </roll> <pitch> 0 </pitch> <yaw> 0 </yaw> </orient>
      </thruster>
    </engine>
  </propulsion>

  <external_reactions>
    <force name="thrust" frame="BODY" unit="LBS">
      <function> <property> propulsion/x8/thrust-lbs </property> </function>
      <location unit="M"> <x> 0 </x> <y> 0 </y> <z> 0 </z> </location>
      <direction> <x> 1 </x> <y> 0 </y> <z> 0 </z> </direction>
    </force>
  </external_reactions>

  <!-- Scale factors of fwexp's model perturbation (fwexp/sim/perturb.py), 1 = this model;
       perturb/ballast-count names how many of the last point masses are ballast. -->
  <system name="x8-perturbation">
    <property value="1"> perturb/aileron-effectiveness </property>
    <property value="1"> perturb/elevator-effectiveness </property>
    <property value="1"> perturb/thrust-factor </property>
    <property value="10"> perturb/ballast-count </property>
  </system>

  <system name="x8-propulsion">
    <channel name="thrust">
      <!-- Vd - Va = throttle (k_motor - Va), k_motor = 37.42 m/s = 122.769 ft/s (PyFly). -->
      <fcs_function name="propulsion/x8/slip-fps">
        <function>
          <product>
            <property> fcs/throttle-pos-norm </property>
            <difference>
              <value> 122.769029 </value>
              <property> velocities/vt-fps </property>
            </difference>
          </product>
        </function>
      </fcs_function>
      <!-- PyFly's thrust law in lbf (slug, ft, s are consistent): S_prop = 0.101788 m2 = 1.095633 ft2,
           C_prop = 0.248. -->
      <fcs_function name="propulsion/x8/thrust-lbs">
        <function>
          <product>
            <value> 0.5 </value>
            <property> perturb/thrust-factor </property>
            <property> atmosphere/rho-slugs_ft3 </property>
            <value> 1.095633 </value>
            <value> 0.248 </value>
            <sum>
              <property> velocities/vt-fps </property>
              <property> propulsion/x8/slip-fps </property>
            </sum>
            <property> propulsion/x8/slip-fps </property>
          </product>
        </function>
      </fcs_function>
    </channel>
  </system>

  <flight_control name="x8-fcs">
    <channel name="pitch">
      <summer name="fcs/elevator-cmd-total">
        <input> fcs/elevator-cmd-norm </input>
        <input> fcs/pitch-trim-cmd-norm </input>
        <clipto> <min> -1 </min> <max> 1 </max> </clipto>
      </summer>
      <pure_gain name="fcs/virtual-elevator-cmd-rad">
        <input> fcs/elevator-cmd-total </input>
        <gain> 0.523599 </gain>
      </pure_gain>
    </channel>

    <channel name="roll">
      <summer name="fcs/aileron-cmd-total">
        <input> fcs/aileron-cmd-norm </input>
        <input> fcs/roll-trim-cmd-norm </input>
        <clipto> <min> -1 </min> <max> 1 </max> </clipto>
      </summer>
      <pure_gain name="fcs/virtual-aileron-cmd-rad">
        <input> fcs/aileron-cmd-total </input>
        <gain> 0.523599 </gain>
      </pure_gain>
    </channel>

    <!-- Each elevon: PyFly's second-order actuator (w0 = 100 rad/s, zeta = 1.71) is overdamped,
         so it is two first-order lags with poles at 309.71 and 32.29 rad/s; then the rate
         limit of 200 deg/s and the -30..+35 deg travel. Every lag is an <actuator>, not a
         <lag_filter>: in trim mode JSBSim passes actuators straight through, so trim and
         the start of an episode find the surfaces settled at their commands. -->
    <channel name="elevons">
      <summer name="fcs/elevon-left-cmd-rad">
        <input> fcs/virtual-elevator-cmd-rad </input>
        <input> fcs/virtual-aileron-cmd-rad </input>
      </summer>
      <summer name="fcs/elevon-right-cmd-rad">
        <input> fcs/virtual-elevator-cmd-rad </input>
        <input> -fcs/virtual-aileron-cmd-rad </input>
      </summer>
      <actuator name="fcs/elevon-left-fast-rad">
        <input> fcs/elevon-left-cmd-rad </input>
        <lag> 309.71 </lag>
      </actuator>
      <actuator name="fcs/elevon-right-fast-rad">
        <input> fcs/elevon-right-cmd-rad </input>
        <lag> 309.71 </lag>
      </actuator>
      <actuator name="fcs/elevon-left-pos-rad">
        <input> fcs/elevon-left-fast-rad </input>
        <lag> 32.29 </lag>
        <rate_limit> 3.4907 </rate_limit>
        <clipto> <min> -0.523599 </min> <max> 0.610865 </max> </clipto>
      </actuator>
      <actuator name="fcs/elevon-right-pos-rad">
        <input> fcs/elevon-right-fast-rad </input>
        <lag> 32.29 </lag>
        <rate_limit> 3.4907 </rate_limit>
        <clipto> <min> -0.523599 </min> <max> 0.610865 </max> </clipto>
      </actuator>
      <!-- Back to the virtual surfaces the coefficients are written for. -->
      <fcs_function name="fcs/virtual-elevator-pos-rad">
        <function>
          <product> <value> 0.5 </value>
            <sum> <property> fcs/elevon-left-pos-rad </property> <property> fcs/elevon-right-pos-rad </property> </sum>
          </product>
        </function>
      </fcs_function>
      <fcs_function name="fcs/virtual-aileron-pos-rad">
        <function>
          <product> <value> 0.5 </value>
            <difference> <property> fcs/elevon-left-pos-rad </property> <property> fcs/elevon-right-pos-rad </property> </difference>
          </product>
        </function>
      </fcs_function>
    </channel>

    <channel name="throttle">
      <!-- First-order throttle lag, tau = 0.2 s (an actuator for the reason above). -->
      <actuator name="fcs/throttle-lag">
        <input> fcs/throttle-cmd-norm </input>
        <lag> 5.0 </lag>
        <clipto> <min> 0 </min> <max> 1 </max> </clipto>
        <output> fcs/throttle-pos-norm </output>
      </actuator>
    </channel>
  </flight_control>

  <aerodynamics>
    <!-- Stall blend of PyFly: 0 in attached flow, 1 in the flat-plate regime
         (M = 50, alpha0 = 0.267 rad). -->
    <function name="aero/x8/sigma">
      <quotient>
        <sum>
          <value> 1 </value>
          <exp> <product> <value> -50 </value> <difference> <property> aero/alpha-rad </property> <value> 0.267 </value> </difference> </product> </exp>
          <exp> <product> <value> 50 </value> <sum> <property> aero/alpha-rad </property> <value> 0.267 </value> </sum> </product> </exp>
        </sum>
        <product>
          <sum> <value> 1 </value>
            <exp> <product> <value> -50 </value> <difference> <property> aero/alpha-rad </property> <value> 0.267 </value> </difference> </product> </exp>
          </sum>
          <sum> <value> 1 </value>
            <exp> <product> <value> 50 </value> <sum> <property> aero/alpha-rad </property> <value> 0.267 </value> </sum> </product> </exp>
          </sum>
        </product>
      </quotient>
    </function>
    <function name="aero/x8/one-minus-sigma">
      <difference> <value> 1 </value> <property> aero/x8/sigma </property> </difference>
    </function>
    <!-- C_L0 + C_La alpha, shared by lift and induced drag. -->
    <function name="aero/x8/CL-linear">
      <sum> <value> 0.086736 </value> <product> <value> 4.020328 </value> <property> aero/alpha-rad </property> </product> </sum>
    </function>
    <function name="aero/x8/sign-alpha">
      <sign> <property> aero/alpha-rad </property> </sign>
    </function>

    <axis name="LIFT">
      <function name="aero/force/Lift_alpha">
        <description>Lift: blend of linear lift and flat plate</description>
        <product>
          <property> aero/qbar-psf </property> <property> metrics/Sw-sqft </property>
          <sum>
            <product> <property> aero/x8/one-minus-sigma </property> <property> aero/x8/CL-linear </property> </product>
            <product> <property> aero/x8/sigma </property> <value> 2 </value> <property> aero/x8/sign-alpha </property>
              <sin> <property> aero/alpha-rad </property> </sin> <sin> <property> aero/alpha-rad </property> </sin>
              <cos> <property> aero/alpha-rad </property> </cos>
            </product>
          </sum>
        </product>
      </function>
      <function name="aero/force/Lift_q">
        <description>Lift due to pitch rate (chord-based)</description>
        <product>
          <property> aero/qbar-psf </property> <property> metrics/Sw-sqft </property>
          <property> aero/ci2vel </property> <property> velocities/q-aero-rad_sec </property>
          <value> 3.87 </value>
        </product>
      </function>
      <function name="aero/force/Lift_de">
        <description>Lift due to elevator</description>
        <product>
          <property> aero/qbar-psf </property> <property> metrics/Sw-sqft </property>
          <property> fcs/virtual-elevator-pos-rad </property> <value> 0.278074 </value>
        </product>
      </function>
    </axis>

    <axis name="DRAG">
      <function name="aero/force/Drag_parasitic">
        <description>Parasitic drag C_Dp</description>
        <product> <property> aero/qbar-psf </property> <property> metrics/Sw-sqft </property> <value> 0.0102 </value> </product>
      </function>
      <function name="aero/force/Drag_induced">
        <description>Induced drag (1 - sigma) (C_L0 + C_La alpha)^2 / (pi e AR), e = 0.9935, AR = 5.88</description>
        <product>
          <property> aero/qbar-psf </property> <property> metrics/Sw-sqft </property>
          <property> aero/x8/one-minus-sigma </property>
          <property> aero/x8/CL-linear </property> <property> aero/x8/CL-linear </property>
          <value> 0.0544885 </value>
        </product>
      </function>
      <function name="aero/force/Drag_flat_plate">
        <description>Flat-plate drag 2 sign(alpha) sin^3(alpha), weighted by sigma (as PyFly)</description>
        <product>
          <property> aero/qbar-psf </property> <property> metrics/Sw-sqft </property>
          <property> aero/x8/sigma </property> <value> 2 </value> <property> aero/x8/sign-alpha </property>
          <sin> <property> aero/alpha-rad </property> </sin> <sin> <property> aero/alpha-rad </property> </sin>
          <sin> <property> aero/alpha-rad </property> </sin>
        </product>
      </function>
      <function name="aero/force/Drag_beta">
        <description>Drag due to sideslip C_Db1 beta + C_Db2 beta^2</description>
        <product>
          <property> aero/qbar-psf </property> <property> metrics/Sw-sqft </property>
          <sum>
            <product> <value> -0.005843 </value> <property> aero/beta-rad </property> </product>
            <product> <value> 0.147812 </value> <property> aero/beta-rad </property> <property> aero/beta-rad </property> </product>
          </sum>
        </product>
      </function>
      <function name="aero/force/Drag_de">
        <description>Drag due to elevator C_Dde de^2 (C_Dq = 0 in the source)</description>
        <product>
          <property> aero/qbar-psf </property> <property> metrics/Sw-sqft </property>
          <property> fcs/virtual-elevator-pos-rad </property> <property> fcs/virtual-elevator-pos-rad </property>
          <value> 0.063347 </value>
        </product>
      </function>
    </axis>

    <axis name="SIDE">
      <function name="aero/force/Side">
        <description>Side force C_Yb beta + C_Yp p~ + C_Yr r~ + C_Yda da</description>
        <product>
          <property> aero/qbar-psf </property> <property> metrics/Sw-sqft </property>
          <sum>
            <product> <value> -0.223872 </value> <property> aero/beta-rad </property> </product>
            <product> <value> -0.137355 </value> <property> aero/bi2vel </property> <property> velocities/p-aero-rad_sec </property> </product>
            <product> <value> 0.083869 </value> <property> aero/bi2vel </property> <property> velocities/r-aero-rad_sec </property> </product>
            <product> <value> 0.043276 </value> <property> fcs/virtual-aileron-pos-rad </property> </product>
          </sum>
        </product>
      </function>
    </axis>

    <axis name="ROLL">
      <function name="aero/moment/Roll">
        <description>Roll moment C_lb beta + C_lp p~ + C_lr r~ + C_lda da</description>
        <product>
          <property> aero/qbar-psf </property> <property> metrics/Sw-sqft </property> <property> metrics/bw-ft </property>
          <sum>
            <product> <value> -0.084896 </value> <property> aero/beta-rad </property> </product>
            <product> <value> -0.404198 </value> <property> aero/bi2vel </property> <property> velocities/p-aero-rad_sec </property> </product>
            <product> <value> 0.055521 </value> <property> aero/bi2vel </property> <property> velocities/r-aero-rad_sec </property> </product>
            <product> <value> 0.120188 </value> <property> fcs/virtual-aileron-pos-rad </property> <property> perturb/aileron-effectiveness </property> </product>
          </sum>
        </product>
      </function>
      <function name="aero/moment/Roll_propeller_torque">
        <description>Propeller reaction torque -k_T_P (k_Omega throttle)^2 = -0.754 N m at full throttle, in lbf ft</description>
        <product>
          <value> -0.556341 </value>
          <property> fcs/throttle-pos-norm </property> <property> fcs/throttle-pos-norm </property>
        </product>
      </function>
    </axis>

    <axis name="PITCH">
      <function name="aero/moment/Pitch_alpha">
        <description>Pitch moment: (1 - sigma)(C_m0 + C_ma alpha) + sigma C_mfp sign(alpha) sin^2(alpha)</description>
        <product>
          <property> aero/qbar-psf </property> <property> metrics/Sw-sqft </property> <property> metrics/cbarw-ft </property>
          <sum>
            <product> <property> aero/x8/one-minus-sigma </property>
              <sum> <value> 0.018 </value> <product> <value> -0.2524 </value> <property> aero/alpha-rad </property> </product> </sum>
            </product>
            <product> <property> aero/x8/sigma </property> <value> -0.2168 </value> <property> aero/x8/sign-alpha </property>
              <sin> <property> aero/alpha-rad </property> </sin> <sin> <property> aero/alpha-rad </property> </sin>
            </product>
          </sum>
        </product>
      </function>
      <function name="aero/moment/Pitch_q">
        <description>Pitch damping C_mq, non-dimensionalised with the span as in PyFly (b q / 2V)</description>
        <product>
          <property> aero/qbar-psf </property> <property> metrics/Sw-sqft </property> <property> metrics/cbarw-ft </property>
          <property> aero/bi2vel </property> <property> velocities/q-aero-rad_sec </property>
          <value> -1.301237 </value>
        </product>
      </function>
      <function name="aero/moment/Pitch_de">
        <description>Pitch moment due to elevator</description>
        <product>
          <property> aero/qbar-psf </property> <property> metrics/Sw-sqft </property> <property> metrics/cbarw-ft </property>
          <property> fcs/virtual-elevator-pos-rad </property> <value> -0.2292 </value>
          <property> perturb/elevator-effectiveness </property>
        </product>
      </function>
    </axis>

    <axis name="YAW">
      <function name="aero/moment/Yaw">
        <description>Yaw moment C_nb beta + C_np p~ + C_nr r~ + C_nda da</description>
        <product>
          <property> aero/qbar-psf </property> <property> metrics/Sw-sqft </property> <property> metrics/bw-ft </property>
          <sum>
            <product> <value> 0.0283 </value> <property> aero/beta-rad </property> </product>
            <product> <value> 0.004366 </value> <property> aero/bi2vel </property> <property> velocities/p-aero-rad_sec </property> </product>
            <product> <value> -0.072 </value> <property> aero/bi2vel </property> <property> velocities/r-aero-rad_sec </property> </product>
            <product> <value> -0.00339 </value> <property> fcs/virtual-aileron-pos-rad </property> <property> perturb/aileron-effectiveness </property> </product>
          </sum>
        </product>
      </function>
    </axis>
  </aerodynamics>
</fdm_config>
