// The scene matched with matched.ray for the POV-Ray comparison (scripts/povray-compare).
// Render: povray +Imatched.pov +W640 +H480 +A0.0 +AM1 +R4 -J +WT2 +FE -D
// Same camera, triangles, spheres, light and Phong terms as matched.ray. POV-Ray is
// left-handed: `right -x*4/3` makes the camera right-handed like turboray's. turboray's depth 4
// (four levels of secondary rays) is POV-Ray's max_trace_level 5 (the primary ray is level 1).
// The spherical light: a disc of radius 4 facing the shaded point (`circular orient`),
// 8 x 8 jittered samples; `#declare LightSamples` and `Adaptive` are set by the script.
#version 3.7;
#ifndef (LightSamples) #declare LightSamples = 8; #end
global_settings { assumed_gamma 1.0 ambient_light rgb 1 max_trace_level 5 }
background { rgb <0.02, 0.02, 0.03> }
camera { perspective location <-4, 24, -58> look_at <1, 2, 2> right -x*4/3 up y angle 40 }
light_source {
  <-20, 40, -15> rgb <1, 0.97, 0.9>
  area_light <8, 0, 0>, <0, 0, 8>, LightSamples, LightSamples
  jitter circular orient
  #ifdef (Adaptive) adaptive Adaptive #end
}
#declare Ball = finish { ambient 0.1 diffuse 1 phong 0.6 phong_size 90 }
#declare Floor = texture {
  pigment { checker rgb <0.05, 0.45, 0.12> rgb <0.8, 0.8, 0.75> scale 10 }
  finish { ambient 0.1 diffuse 1 }
}
triangle { <-150, 0, -150>, <-150, 0, 150>, <150, 0, 150> texture { Floor } }
triangle { <-150, 0, -150>, <150, 0, 150>, <150, 0, -150> texture { Floor } }
sphere { <0, 4, 2>, 4 pigment { rgb 0.02 } finish { ambient 0.1 diffuse 1 phong 0.6 phong_size 90 reflection 0.8 } }
sphere { <-9, 2.9, -3>, 2.9 pigment { rgb <0.75, 0.05, 0.04> } finish { Ball } }
sphere { <8, 2.9, -5>, 2.9 pigment { rgb <0.8, 0.6, 0.02> } finish { Ball } }
sphere { <-5, 2.9, 12>, 2.9 pigment { rgb <0.05, 0.12, 0.7> } finish { Ball } }
sphere { <9, 2.9, 10>, 2.9 pigment { rgb <0.8, 0.8, 0.75> } finish { Ball } }
