<?xml version="1.0" encoding="utf-8"?>
<!-- Test fixture in 3D Slicer's presets.xml format (values made for these tests). -->
<MRML>
  <VolumeProperty selected="false" name="Test-CT-Bone" gradientOpacity="4 0 1 255 1" specularPower="10" scalarOpacity="8 -3024 0 100 0 600 0.7 3071 0.7" specular="0.2" shade="1" ambient="0.1" colorTransfer="16 -3024 0 0 0 100 0.7 0.3 0.3 600 0.9 0.8 0.55 3071 1 1 1" diffuse="0.9" interpolation="1"/>
  <VolumeProperty selected="false" name="Test-MR" specularPower="1" scalarOpacity="6 0 0 40 0.15 220 0.4" specular="0" shade="1" ambient="0.2" colorTransfer="12 0 0 0 0 40 0.4 0.15 0.08 220 0.85 0.83 0.79" diffuse="1" interpolation="1"/>
</MRML>
