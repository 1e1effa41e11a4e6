# Publish log segments of 1024 records (the least): a test run of a few thousand steps goes through several, which
# the launcher reads and deletes as the run goes.
/**:
  ros__parameters:
    publish_log_segment: 1024
