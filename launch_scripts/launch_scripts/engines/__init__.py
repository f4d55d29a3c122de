"""The two engines that run one swarm mission and return the same summary.

  inprocess  the world, the radio and every controller in one Python process (answer_step, no DDS)
  ros        one process per node over real DDS: starts swarm.process_list, reads the world's result

Both drive world_sim.core.swarm_step.SwarmStep; test_engines checks that they agree.
"""
