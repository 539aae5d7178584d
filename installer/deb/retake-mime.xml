<?xml version="1.0" encoding="UTF-8"?>
<!-- A retake project is a folder (NAME.retake); the small file open.retake-project inside it
     is what a file manager opens with retake. -->
<mime-info xmlns="http://www.freedesktop.org/standards/shared-mime-info">
  <mime-type type="application/x-retake-project">
    <comment>retake project</comment>
    <icon name="retake"/>
    <glob pattern="*.retake-project"/>
  </mime-type>
</mime-info>
