<?xml version="1.0"?>
<!-- Thruster of the placeholder engine; it passes on zero power, so zero thrust. -->
<direct name="x8_direct">
</direct>
