"""ament_python package snake_head_msgs_py: snake_head interface contract: topic names, QoS profiles and typed codecs between Python dataclasses and standard ROS messages"""


from setuptools import find_packages, setup

package_name = "snake_head_msgs_py"

data_files = [
    ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
    ("share/" + package_name, ["package.xml"]),
]


setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=data_files,
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="snake_head developers",
    maintainer_email="dev@snake-head.invalid",
    description="snake_head interface contract: topic names, QoS profiles and typed codecs between Python dataclasses and standard ROS messages",
    license="Apache-2.0",
    entry_points={"console_scripts": []},
)
